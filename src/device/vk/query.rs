//! GPU timestamps: how long the device spent on a stretch of a command buffer.
use super::{Device, Recorder, VkError};
use ash::vk;
use std::sync::Arc;

/// A pool of `count` timestamp queries; freed on drop.
pub struct TimestampQueries {
    device: Arc<Device>,
    pub(crate) pool: vk::QueryPool,
    count: u32,
}

impl TimestampQueries {
    /// `None` when the device's queue cannot write timestamps (`timestampValidBits` = 0).
    pub fn new(device: &Arc<Device>, count: u32) -> Result<Option<TimestampQueries>, VkError> {
        if device.info.timestamp_valid_bits == 0 {
            return Ok(None);
        }
        let info = vk::QueryPoolCreateInfo::default().query_type(vk::QueryType::TIMESTAMP).query_count(count);
        // SAFETY: valid create info on a live device; destroyed in Drop.
        let pool = unsafe { device.raw.create_query_pool(&info, None) }?;
        Ok(Some(TimestampQueries { device: device.clone(), pool, count }))
    }

    /// Seconds between timestamps `first` and `second`, once the submission that wrote both
    /// has completed (every submission here waits for its fence). `None` if not available.
    pub fn seconds_between(&self, first: u32, second: u32) -> Result<Option<f64>, VkError> {
        let mut ticks = vec![[0u64; 2]; self.count as usize];
        // SAFETY: the pool has `count` queries; each result is a (value, availability) pair of
        // u64, which is what `ticks` holds.
        let result = unsafe {
            self.device.raw.get_query_pool_results(
                self.pool,
                0,
                &mut ticks,
                vk::QueryResultFlags::TYPE_64 | vk::QueryResultFlags::WITH_AVAILABILITY,
            )
        };
        match result {
            Ok(()) | Err(vk::Result::NOT_READY) => {}
            Err(e) => return Err(e.into()),
        }
        let (a, b) = (ticks[first as usize], ticks[second as usize]);
        if a[1] == 0 || b[1] == 0 {
            return Ok(None);
        }
        let bits = self.device.info.timestamp_valid_bits;
        let mask = if bits >= 64 { u64::MAX } else { (1u64 << bits) - 1 };
        let elapsed = (b[0] & mask).wrapping_sub(a[0] & mask) & mask;
        Ok(Some(elapsed as f64 * self.device.info.timestamp_period_ns as f64 * 1e-9))
    }
}

impl Drop for TimestampQueries {
    fn drop(&mut self) {
        // SAFETY: every submission that wrote to the pool was waited for.
        unsafe { self.device.raw.destroy_query_pool(self.pool, None) };
    }
}

impl Recorder<'_> {
    /// Resets every query of `queries` (before writing them again in this command buffer).
    pub fn reset_queries(&mut self, queries: &TimestampQueries) {
        // SAFETY: the pool is alive for the submission; the range is within it.
        unsafe { self.device.raw.cmd_reset_query_pool(self.cmd, queries.pool, 0, queries.count) };
    }

    /// Writes timestamp `index` once all earlier commands have completed.
    pub fn write_timestamp(&mut self, queries: &TimestampQueries, index: u32) {
        assert!(index < queries.count, "timestamp index out of range");
        // SAFETY: as in `reset_queries`; the query was reset earlier in this command buffer.
        unsafe {
            self.device.raw.cmd_write_timestamp(self.cmd, vk::PipelineStageFlags::BOTTOM_OF_PIPE, queries.pool, index)
        };
    }
}
