//! Instance, validation messenger, physical-device choice and the logical device.
use super::error::VkError;
use ash::vk;
use gpu_allocator::vulkan::{Allocator, AllocatorCreateDesc};
use raw_window_handle::{HasDisplayHandle, HasWindowHandle};
use std::ffi::{c_void, CStr};
use std::mem::ManuallyDrop;
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Arc, Mutex};

const VALIDATION_LAYER: &CStr = c"VK_LAYER_KHRONOS_validation";

/// Device extensions neelab cannot run without.
const REQUIRED_EXTENSIONS: [&CStr; 3] = [
    ash::khr::acceleration_structure::NAME,
    ash::khr::ray_tracing_pipeline::NAME,
    ash::khr::deferred_host_operations::NAME,
];

/// Device extensions presenting to a window needs in addition.
const PRESENT_EXTENSIONS: [&CStr; 2] = [ash::khr::swapchain::NAME, ash::khr::dynamic_rendering::NAME];

/// A window the device presents to: anything with raw window and display handles. The
/// device keeps it alive (an `Arc`) for as long as its surface exists, which is what makes
/// creating the surface sound.
pub trait PresentTarget: HasWindowHandle + HasDisplayHandle + Send + Sync {}
impl<T: HasWindowHandle + HasDisplayHandle + Send + Sync> PresentTarget for T {}

/// How to open the device.
#[derive(Clone, Default)]
pub struct DeviceOptions {
    /// Enable VK_LAYER_KHRONOS_validation and count its messages.
    pub validation: bool,
    /// Fail when the validation layer is not installed (tests); otherwise warn and go on.
    pub require_validation: bool,
    /// Case-insensitive substring of the device name to use instead of the automatic choice.
    pub device_name: Option<String>,
    /// Present to this window: the device then also needs a queue that can present to it,
    /// VK_KHR_swapchain and VK_KHR_dynamic_rendering (see `vk::Swapchain`).
    pub window: Option<Arc<dyn PresentTarget>>,
}

impl std::fmt::Debug for DeviceOptions {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DeviceOptions")
            .field("validation", &self.validation)
            .field("require_validation", &self.require_validation)
            .field("device_name", &self.device_name)
            .field("window", &self.window.is_some())
            .finish()
    }
}

impl DeviceOptions {
    /// Validation on in debug builds and whenever `NEELAB_VALIDATION=1`;
    /// `NEELAB_REQUIRE_VALIDATION=1` makes a missing layer an error (the test command sets both).
    pub fn from_env(device_name: Option<String>) -> Self {
        let env_on = |k: &str| std::env::var(k).is_ok_and(|v| v == "1");
        DeviceOptions {
            validation: cfg!(debug_assertions) || env_on("NEELAB_VALIDATION"),
            require_validation: env_on("NEELAB_REQUIRE_VALIDATION"),
            device_name,
            window: None,
        }
    }
}

/// What the ray-tracing pipeline and acceleration structures need to know of the device.
#[derive(Debug, Clone)]
pub struct DeviceInfo {
    pub name: String,
    pub kind: String,
    /// A CPU implementation (lavapipe): what `--backend auto` decides by.
    pub is_cpu: bool,
    pub driver: String,
    pub api_version: String,
    pub shader_group_handle_size: u32,
    pub shader_group_handle_alignment: u32,
    pub shader_group_base_alignment: u32,
    pub max_ray_recursion_depth: u32,
    pub min_scratch_offset_alignment: u32,
    /// VK_EXT_shader_atomic_float's shaderBufferFloat32AtomicAdd is enabled (optional; the
    /// per-light statistics need it).
    pub float_atomic_add: bool,
    /// VK_KHR_ray_query is enabled (optional; `--backend query` and the bench's ray-query
    /// ceiling need it).
    pub ray_query: bool,
    /// shaderFloat64 is enabled (optional; `--backend software` decides the hits its f32
    /// triangle test cannot in f64).
    pub float64: bool,
    /// VK_NV_ray_tracing_invocation_reorder's rayTracingInvocationReorder is enabled
    /// (optional; `--invocation-reorder` needs it).
    pub invocation_reorder: bool,
    /// Nanoseconds per timestamp tick.
    pub timestamp_period_ns: f32,
    /// Valid bits of timestamps on the queue (0: the queue cannot time work).
    pub timestamp_valid_bits: u32,
}

/// One physical device and whether it can run neelab (for `neelab devices`).
#[derive(Debug, Clone)]
pub struct DeviceSummary {
    pub name: String,
    pub kind: String,
    /// `None` when usable, otherwise what is missing.
    pub missing: Option<String>,
}

/// Messages of the validation layer. Tests assert `error_count() == 0`.
#[derive(Debug, Default)]
pub struct ValidationLog {
    errors: AtomicU32,
    warnings: AtomicU32,
    messages: Mutex<Vec<String>>,
}

impl ValidationLog {
    /// Validation errors and warnings so far (any of them fails a test).
    pub fn error_count(&self) -> u32 {
        self.errors.load(Ordering::SeqCst) + self.warnings.load(Ordering::SeqCst)
    }

    pub fn messages(&self) -> Vec<String> {
        self.messages.lock().map(|m| m.clone()).unwrap_or_default()
    }

    fn record(&self, severity: vk::DebugUtilsMessageSeverityFlagsEXT, message: String) {
        if severity.contains(vk::DebugUtilsMessageSeverityFlagsEXT::ERROR) {
            self.errors.fetch_add(1, Ordering::SeqCst);
        } else {
            self.warnings.fetch_add(1, Ordering::SeqCst);
        }
        eprintln!("[vulkan validation] {message}");
        if let Ok(mut m) = self.messages.lock() {
            m.push(message);
        }
    }
}

/// Called by the validation layer.
///
/// # Safety
/// The loader passes a valid `data` for the duration of the call; `user` is the
/// `ValidationLog` pointer we registered, kept alive by `Device::validation` until the
/// messenger is destroyed.
unsafe extern "system" fn debug_callback(
    severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    _types: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    user: *mut c_void,
) -> vk::Bool32 {
    // SAFETY: see the function's contract above.
    let (log, message) = unsafe {
        let log = &*(user as *const ValidationLog);
        let message = if data.is_null() || (*data).p_message.is_null() {
            String::from("(no message)")
        } else {
            CStr::from_ptr((*data).p_message).to_string_lossy().into_owned()
        };
        (log, message)
    };
    log.record(severity, message);
    vk::FALSE
}

/// The Vulkan instance, chosen device, its queue, the memory allocator and the extension
/// function tables. Shared by every resource through `Arc<Device>`.
pub struct Device {
    /// Keeps libvulkan loaded for as long as the device lives.
    _entry: ash::Entry,
    pub(crate) instance: ash::Instance,
    debug: Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
    pub(crate) raw: ash::Device,
    pub(crate) queue: Mutex<vk::Queue>,
    pub(crate) command_pool: Mutex<vk::CommandPool>,
    pub(crate) accel: ash::khr::acceleration_structure::Device,
    pub(crate) rt: ash::khr::ray_tracing_pipeline::Device,
    pub(crate) allocator: ManuallyDrop<Mutex<Allocator>>,
    validation: Option<Arc<ValidationLog>>,
    pub info: DeviceInfo,
    pub(crate) physical: vk::PhysicalDevice,
    pub(crate) queue_family: u32,
    /// The window surface (only for a device opened with `DeviceOptions::window`).
    pub(crate) surface: Option<(ash::khr::surface::Instance, vk::SurfaceKHR)>,
    pub(crate) dynamic_rendering: Option<ash::khr::dynamic_rendering::Device>,
    /// Keeps the window of `surface` alive until the surface is destroyed (declared last, so
    /// it is released after `Drop::drop` destroyed the surface).
    _window: Option<Arc<dyn PresentTarget>>,
}

fn load_entry() -> Result<ash::Entry, VkError> {
    // SAFETY: loading libvulkan runs its initialisers; it is the system's Vulkan loader, and
    // nothing else in this process is unloading it concurrently.
    unsafe { ash::Entry::load() }.map_err(|e| VkError::Loader(e.to_string()))
}

fn device_kind(t: vk::PhysicalDeviceType) -> (&'static str, u32) {
    match t {
        vk::PhysicalDeviceType::DISCRETE_GPU => ("discrete GPU", 0),
        vk::PhysicalDeviceType::INTEGRATED_GPU => ("integrated GPU", 1),
        vk::PhysicalDeviceType::VIRTUAL_GPU => ("virtual GPU", 2),
        vk::PhysicalDeviceType::CPU => ("CPU", 3),
        _ => ("other", 4),
    }
}

/// Why `pd` cannot run neelab, or `None` if it can.
fn missing_requirements(instance: &ash::Instance, pd: vk::PhysicalDevice, present: bool) -> Option<String> {
    // SAFETY: `pd` was returned by `enumerate_physical_devices` of this live instance; the
    // queried structs are plain outputs with a correctly chained `p_next`.
    unsafe {
        let props = instance.get_physical_device_properties(pd);
        if props.api_version < vk::API_VERSION_1_2 {
            return Some(format!(
                "Vulkan {}.{} < 1.2",
                vk::api_version_major(props.api_version),
                vk::api_version_minor(props.api_version)
            ));
        }
        let exts = instance.enumerate_device_extension_properties(pd).unwrap_or_default();
        let has = |name: &CStr| exts.iter().any(|e| e.extension_name_as_c_str().is_ok_and(|n| n == name));
        let present_extensions: &[&CStr] = if present { &PRESENT_EXTENSIONS } else { &[] };
        let missing: Vec<String> = REQUIRED_EXTENSIONS
            .iter()
            .chain(present_extensions)
            .filter(|n| !has(n))
            .map(|n| n.to_string_lossy().into_owned())
            .collect();
        if !missing.is_empty() {
            return Some(format!("missing extensions {}", missing.join(", ")));
        }
        let mut f12 = vk::PhysicalDeviceVulkan12Features::default();
        let mut fas = vk::PhysicalDeviceAccelerationStructureFeaturesKHR::default();
        let mut frt = vk::PhysicalDeviceRayTracingPipelineFeaturesKHR::default();
        let mut fdr = vk::PhysicalDeviceDynamicRenderingFeaturesKHR::default();
        let mut f2 = vk::PhysicalDeviceFeatures2::default().push_next(&mut f12).push_next(&mut fas).push_next(&mut frt);
        if present {
            f2 = f2.push_next(&mut fdr);
        }
        instance.get_physical_device_features2(pd, &mut f2);
        let int64 = f2.features.shader_int64;
        if present && fdr.dynamic_rendering == vk::FALSE {
            return Some("missing feature dynamicRendering".into());
        }
        let checks = [
            (f12.buffer_device_address, "bufferDeviceAddress"),
            (f12.scalar_block_layout, "scalarBlockLayout"),
            (f12.descriptor_indexing, "descriptorIndexing"),
            (f12.runtime_descriptor_array, "runtimeDescriptorArray"),
            (f12.shader_sampled_image_array_non_uniform_indexing, "shaderSampledImageArrayNonUniformIndexing"),
            (int64, "shaderInt64"),
            (fas.acceleration_structure, "accelerationStructure"),
            (frt.ray_tracing_pipeline, "rayTracingPipeline"),
        ];
        let missing: Vec<&str> = checks.iter().filter(|c| c.0 == vk::FALSE).map(|c| c.1).collect();
        if !missing.is_empty() {
            return Some(format!("missing features {}", missing.join(", ")));
        }
        let families = instance.get_physical_device_queue_family_properties(pd);
        if !families.iter().any(|f| f.queue_flags.contains(vk::QueueFlags::COMPUTE)) {
            return Some("no compute queue".into());
        }
        None
    }
}

fn device_name(instance: &ash::Instance, pd: vk::PhysicalDevice) -> (String, vk::PhysicalDeviceType) {
    // SAFETY: `pd` belongs to this live instance.
    let props = unsafe { instance.get_physical_device_properties(pd) };
    let name = props.device_name_as_c_str().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    (name, props.device_type)
}

fn create_instance(entry: &ash::Entry, validation: bool, extra: &[*const i8]) -> Result<ash::Instance, VkError> {
    let app = vk::ApplicationInfo::default()
        .application_name(c"neelab")
        .engine_name(c"neelab")
        .api_version(vk::API_VERSION_1_2);
    let layers: Vec<*const i8> = if validation { vec![VALIDATION_LAYER.as_ptr()] } else { vec![] };
    let mut extensions: Vec<*const i8> = extra.to_vec();
    if validation {
        extensions.push(ash::ext::debug_utils::NAME.as_ptr());
    }
    let info = vk::InstanceCreateInfo::default()
        .application_info(&app)
        .enabled_layer_names(&layers)
        .enabled_extension_names(&extensions);
    // SAFETY: every pointer in `info` points into locals that outlive the call.
    unsafe { entry.create_instance(&info, None) }.map_err(|e| match e {
        vk::Result::ERROR_INCOMPATIBLE_DRIVER => VkError::NoRayTracingDevice(
            "The Vulkan loader found no driver (vkCreateInstance: ERROR_INCOMPATIBLE_DRIVER).".into(),
        ),
        vk::Result::ERROR_LAYER_NOT_PRESENT => VkError::ValidationLayerMissing,
        e => e.into(),
    })
}

/// Every physical device with whether it can run neelab.
pub fn list_devices() -> Result<Vec<DeviceSummary>, VkError> {
    let entry = load_entry()?;
    let instance = create_instance(&entry, false, &[])?;
    // SAFETY: the instance is live until destroyed at the end of this function, and no
    // object created from it survives.
    unsafe {
        let pds = instance.enumerate_physical_devices().unwrap_or_default();
        let out = pds
            .iter()
            .map(|&pd| {
                let (name, t) = device_name(&instance, pd);
                DeviceSummary {
                    name,
                    kind: device_kind(t).0.into(),
                    missing: missing_requirements(&instance, pd, false),
                }
            })
            .collect();
        instance.destroy_instance(None);
        Ok(out)
    }
}

impl Device {
    /// Opens the best ray-tracing device: a discrete GPU, then an integrated one, then any
    /// other (llvmpipe last); `options.device_name` overrides the order. With
    /// `options.window`, only devices that can present to it are candidates.
    pub fn new(options: &DeviceOptions) -> Result<Arc<Device>, VkError> {
        let entry = load_entry()?;
        let mut validation = options.validation;
        if validation {
            // SAFETY: plain query of the loader.
            let layers = unsafe { entry.enumerate_instance_layer_properties() }?;
            let present = layers.iter().any(|l| l.layer_name_as_c_str().is_ok_and(|n| n == VALIDATION_LAYER));
            if !present {
                if options.require_validation {
                    return Err(VkError::ValidationLayerMissing);
                }
                eprintln!("warning: Vulkan validation requested but VK_LAYER_KHRONOS_validation is not installed; running without it");
                validation = false;
            }
        }
        let window_handles = match &options.window {
            Some(w) => {
                let display = w.display_handle().map_err(|e| VkError::Usage(format!("window display handle: {e}")))?;
                let window = w.window_handle().map_err(|e| VkError::Usage(format!("window handle: {e}")))?;
                Some((display.as_raw(), window.as_raw()))
            }
            None => None,
        };
        let surface_extensions: &[*const i8] = match window_handles {
            Some((display, _)) => ash_window::enumerate_required_extensions(display)?,
            None => &[],
        };
        let instance = create_instance(&entry, validation, surface_extensions)?;
        let log = validation.then(|| Arc::new(ValidationLog::default()));
        let debug = match &log {
            Some(log) => {
                let loader = ash::ext::debug_utils::Instance::new(&entry, &instance);
                let info = vk::DebugUtilsMessengerCreateInfoEXT::default()
                    .message_severity(
                        vk::DebugUtilsMessageSeverityFlagsEXT::WARNING | vk::DebugUtilsMessageSeverityFlagsEXT::ERROR,
                    )
                    .message_type(
                        vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION | vk::DebugUtilsMessageTypeFlagsEXT::GENERAL,
                    )
                    .pfn_user_callback(Some(debug_callback))
                    .user_data(Arc::as_ptr(log) as *mut c_void);
                // SAFETY: the user-data pointer stays valid while `log` (moved into the
                // Device) lives; the messenger is destroyed in Drop before it is released.
                let messenger = unsafe { loader.create_debug_utils_messenger(&info, None) }?;
                Some((loader, messenger))
            }
            None => None,
        };
        // From here on, a failure must destroy what exists: a guard does it.
        struct Partial {
            instance: ash::Instance,
            debug: Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
            surface: Option<(ash::khr::surface::Instance, vk::SurfaceKHR)>,
        }
        impl Drop for Partial {
            fn drop(&mut self) {
                // SAFETY: nothing created from the instance is alive when a `Partial` drops.
                unsafe {
                    if let Some((l, s)) = self.surface.take() {
                        l.destroy_surface(s, None);
                    }
                    if let Some((l, m)) = self.debug.take() {
                        l.destroy_debug_utils_messenger(m, None);
                    }
                    self.instance.destroy_instance(None);
                }
            }
        }
        let mut partial = Partial { instance, debug, surface: None };
        if let Some((display, window)) = window_handles {
            let loader = ash::khr::surface::Instance::new(&entry, &partial.instance);
            // SAFETY: the handles come from a live window that `options.window` keeps alive;
            // the Device stores that Arc and destroys the surface before releasing it.
            let surface = unsafe { ash_window::create_surface(&entry, &partial.instance, display, window, None) }?;
            partial.surface = Some((loader, surface));
        }
        let instance = &partial.instance;
        let present = partial.surface.is_some();
        // A queue family that can run everything: graphics + compute, and present when asked.
        let usable_family = |pd: vk::PhysicalDevice| -> Option<u32> {
            // SAFETY: `pd` belongs to this live instance; the surface (if any) too.
            let families = unsafe { instance.get_physical_device_queue_family_properties(pd) };
            let presents = |i: usize| match &partial.surface {
                // SAFETY: `i` is a queue family index of `pd`; the surface is live.
                Some((loader, surface)) => unsafe {
                    loader.get_physical_device_surface_support(pd, i as u32, *surface).unwrap_or(false)
                },
                None => true,
            };
            let all = vk::QueueFlags::GRAPHICS | vk::QueueFlags::COMPUTE;
            (0..families.len())
                .find(|&i| families[i].queue_flags.contains(all) && presents(i))
                .or_else(|| {
                    (!present)
                        .then(|| {
                            (0..families.len()).find(|&i| families[i].queue_flags.contains(vk::QueueFlags::COMPUTE))
                        })
                        .flatten()
                })
                .map(|i| i as u32)
        };

        // SAFETY: enumeration on a live instance.
        let pds = unsafe { instance.enumerate_physical_devices() }?;
        let mut candidates = Vec::new();
        let mut report = Vec::new();
        for &pd in &pds {
            let (name, t) = device_name(instance, pd);
            let missing = missing_requirements(instance, pd, present)
                .or_else(|| usable_family(pd).is_none().then(|| "no queue that can present to the window".to_string()));
            match missing {
                None => {
                    report.push(format!("  {name} ({}): ray tracing OK", device_kind(t).0));
                    candidates.push((device_kind(t).1, name, pd));
                }
                Some(why) => report.push(format!("  {name} ({}): {why}", device_kind(t).0)),
            }
        }
        if pds.is_empty() {
            report.push("  (the Vulkan loader lists no devices)".into());
        }
        candidates.sort_by_key(|c| c.0);
        let chosen = match &options.device_name {
            Some(wanted) => candidates.iter().find(|c| c.1.to_lowercase().contains(&wanted.to_lowercase())),
            None => candidates.first(),
        };
        let Some(&(_, ref name, physical)) = chosen else {
            return Err(match &options.device_name {
                Some(wanted) if !candidates.is_empty() => {
                    VkError::DeviceNotFound { wanted: wanted.clone(), available: report.join("\n") }
                }
                _ => VkError::NoRayTracingDevice(format!("Devices found:\n{}", report.join("\n"))),
            });
        };
        let name = name.clone();

        // SAFETY: `physical` is a device of this instance; all structs are outputs.
        let (props, rt_props, as_props, driver, families) = unsafe {
            let mut rt_props = vk::PhysicalDeviceRayTracingPipelinePropertiesKHR::default();
            let mut as_props = vk::PhysicalDeviceAccelerationStructurePropertiesKHR::default();
            let mut driver = vk::PhysicalDeviceDriverProperties::default();
            let mut p2 = vk::PhysicalDeviceProperties2::default()
                .push_next(&mut rt_props)
                .push_next(&mut as_props)
                .push_next(&mut driver);
            instance.get_physical_device_properties2(physical, &mut p2);
            let props = p2.properties;
            let driver_info = format!(
                "{} {}",
                driver.driver_name_as_c_str().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default(),
                driver.driver_info_as_c_str().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()
            );
            (props, rt_props, as_props, driver_info, instance.get_physical_device_queue_family_properties(physical))
        };
        let queue_family = usable_family(physical).expect("candidates have a usable queue family");
        let timestamp_valid_bits = families[queue_family as usize].timestamp_valid_bits;

        // The optional extensions the device offers (each still needs its feature bit below).
        // SAFETY: a query on a live physical device of this instance.
        let offered = unsafe { instance.enumerate_device_extension_properties(physical).unwrap_or_default() };
        let offers = |name: &CStr| offered.iter().any(|e| e.extension_name_as_c_str().is_ok_and(|n| n == name));
        // Optional: float atomics for per-light statistics.
        let float_atomic_add = offers(ash::ext::shader_atomic_float::NAME) && {
            let mut f = vk::PhysicalDeviceShaderAtomicFloatFeaturesEXT::default();
            let mut f2 = vk::PhysicalDeviceFeatures2::default().push_next(&mut f);
            // SAFETY: a query on a live physical device with a correctly chained p_next.
            unsafe { instance.get_physical_device_features2(physical, &mut f2) };
            f.shader_buffer_float32_atomic_add == vk::TRUE
        };
        // Optional: ray queries (compute shaders that trace), for the bench's ceiling.
        let ray_query = offers(ash::khr::ray_query::NAME) && {
            let mut f = vk::PhysicalDeviceRayQueryFeaturesKHR::default();
            let mut f2 = vk::PhysicalDeviceFeatures2::default().push_next(&mut f);
            // SAFETY: as above.
            unsafe { instance.get_physical_device_features2(physical, &mut f2) };
            f.ray_query == vk::TRUE
        };
        // Optional: NVIDIA's shader execution reordering, for `--invocation-reorder`.
        let invocation_reorder = offers(ash::nv::ray_tracing_invocation_reorder::NAME) && {
            let mut f = vk::PhysicalDeviceRayTracingInvocationReorderFeaturesNV::default();
            let mut f2 = vk::PhysicalDeviceFeatures2::default().push_next(&mut f);
            // SAFETY: as above.
            unsafe { instance.get_physical_device_features2(physical, &mut f2) };
            f.ray_tracing_invocation_reorder == vk::TRUE
        };
        // Optional: f64 arithmetic in shaders, for the software traversal.
        // SAFETY: as above.
        let float64 = unsafe { instance.get_physical_device_features(physical).shader_float64 == vk::TRUE };
        let priorities = [1.0f32];
        let queue_info =
            [vk::DeviceQueueCreateInfo::default().queue_family_index(queue_family).queue_priorities(&priorities)];
        let mut ext_ptrs: Vec<*const i8> = REQUIRED_EXTENSIONS.iter().map(|n| n.as_ptr()).collect();
        if present {
            ext_ptrs.extend(PRESENT_EXTENSIONS.iter().map(|n| n.as_ptr()));
        }
        let mut fdr = vk::PhysicalDeviceDynamicRenderingFeaturesKHR::default().dynamic_rendering(true);
        if float_atomic_add {
            ext_ptrs.push(ash::ext::shader_atomic_float::NAME.as_ptr());
        }
        if ray_query {
            ext_ptrs.push(ash::khr::ray_query::NAME.as_ptr());
        }
        if invocation_reorder {
            ext_ptrs.push(ash::nv::ray_tracing_invocation_reorder::NAME.as_ptr());
        }
        let mut freorder =
            vk::PhysicalDeviceRayTracingInvocationReorderFeaturesNV::default().ray_tracing_invocation_reorder(true);
        let mut frq = vk::PhysicalDeviceRayQueryFeaturesKHR::default().ray_query(true);
        let mut fatomic = vk::PhysicalDeviceShaderAtomicFloatFeaturesEXT::default()
            .shader_buffer_float32_atomic_add(float_atomic_add);
        let features = vk::PhysicalDeviceFeatures::default().shader_int64(true).shader_float64(float64);
        let mut f12 = vk::PhysicalDeviceVulkan12Features::default()
            .buffer_device_address(true)
            .scalar_block_layout(true)
            .descriptor_indexing(true)
            .runtime_descriptor_array(true)
            // Texture arrays indexed by material (shaders/lib/textures.glsl).
            .shader_sampled_image_array_non_uniform_indexing(true);
        let mut fas = vk::PhysicalDeviceAccelerationStructureFeaturesKHR::default().acceleration_structure(true);
        let mut frt = vk::PhysicalDeviceRayTracingPipelineFeaturesKHR::default().ray_tracing_pipeline(true);
        let device_info = vk::DeviceCreateInfo::default()
            .queue_create_infos(&queue_info)
            .enabled_extension_names(&ext_ptrs)
            .enabled_features(&features)
            .push_next(&mut f12)
            .push_next(&mut fas)
            .push_next(&mut frt);
        let device_info = if float_atomic_add { device_info.push_next(&mut fatomic) } else { device_info };
        let device_info = if present { device_info.push_next(&mut fdr) } else { device_info };
        let device_info = if ray_query { device_info.push_next(&mut frq) } else { device_info };
        let device_info = if invocation_reorder { device_info.push_next(&mut freorder) } else { device_info };
        // SAFETY: every requested extension and feature was checked as supported; pointers
        // in `device_info` point into locals alive for the call.
        let raw = unsafe { instance.create_device(physical, &device_info, None) }?;
        // SAFETY: queue index 0 of a family we created one queue for.
        let queue = unsafe { raw.get_device_queue(queue_family, 0) };
        let pool_info = vk::CommandPoolCreateInfo::default()
            .queue_family_index(queue_family)
            .flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER);
        // SAFETY: valid device and create info.
        let command_pool = match unsafe { raw.create_command_pool(&pool_info, None) } {
            Ok(p) => p,
            Err(e) => {
                // SAFETY: nothing was created from `raw` yet.
                unsafe { raw.destroy_device(None) };
                return Err(e.into());
            }
        };
        let allocator = Allocator::new(&AllocatorCreateDesc {
            instance: instance.clone(),
            device: raw.clone(),
            physical_device: physical,
            debug_settings: Default::default(),
            buffer_device_address: true,
            allocation_sizes: Default::default(),
        });
        let allocator = match allocator {
            Ok(a) => a,
            Err(e) => {
                // SAFETY: only the pool was created from `raw`.
                unsafe {
                    raw.destroy_command_pool(command_pool, None);
                    raw.destroy_device(None);
                }
                return Err(e.into());
            }
        };
        let accel = ash::khr::acceleration_structure::Device::new(instance, &raw);
        let rt = ash::khr::ray_tracing_pipeline::Device::new(instance, &raw);

        let info = DeviceInfo {
            name,
            kind: device_kind(props.device_type).0.into(),
            is_cpu: props.device_type == vk::PhysicalDeviceType::CPU,
            driver: driver.trim().to_string(),
            api_version: format!(
                "{}.{}.{}",
                vk::api_version_major(props.api_version),
                vk::api_version_minor(props.api_version),
                vk::api_version_patch(props.api_version)
            ),
            shader_group_handle_size: rt_props.shader_group_handle_size,
            shader_group_handle_alignment: rt_props.shader_group_handle_alignment,
            shader_group_base_alignment: rt_props.shader_group_base_alignment,
            max_ray_recursion_depth: rt_props.max_ray_recursion_depth,
            min_scratch_offset_alignment: as_props.min_acceleration_structure_scratch_offset_alignment,
            float_atomic_add,
            ray_query,
            float64,
            invocation_reorder,
            timestamp_period_ns: props.limits.timestamp_period,
            timestamp_valid_bits,
        };
        let dynamic_rendering = present.then(|| ash::khr::dynamic_rendering::Device::new(instance, &raw));
        // Disarm the guard: the Device owns instance, messenger and surface now.
        let partial = ManuallyDrop::new(partial);
        // SAFETY: `partial` is never dropped, so each field is moved out exactly once.
        let (instance, debug, surface) = unsafe {
            (std::ptr::read(&partial.instance), std::ptr::read(&partial.debug), std::ptr::read(&partial.surface))
        };
        Ok(Arc::new(Device {
            _entry: entry,
            instance,
            debug,
            raw,
            queue: Mutex::new(queue),
            command_pool: Mutex::new(command_pool),
            accel,
            rt,
            allocator: ManuallyDrop::new(Mutex::new(allocator)),
            validation: log,
            info,
            physical,
            queue_family,
            surface,
            dynamic_rendering,
            _window: options.window.clone(),
        }))
    }

    /// Validation messages (None when validation is off).
    pub fn validation(&self) -> Option<&ValidationLog> {
        self.validation.as_deref()
    }

    /// The validation log itself, to read after the device is gone (teardown messages).
    pub fn validation_log(&self) -> Option<Arc<ValidationLog>> {
        self.validation.clone()
    }

    /// Validation errors + warnings so far (0 when validation is off).
    pub fn validation_error_count(&self) -> u32 {
        self.validation.as_ref().map_or(0, |v| v.error_count())
    }
}

impl Drop for Device {
    fn drop(&mut self) {
        // SAFETY: every resource holds an Arc<Device>, so none is alive now; waiting for idle
        // makes sure no submitted work still uses the pool. Destruction order: allocator
        // (frees its memory blocks), pool, device, messenger, instance.
        unsafe {
            let _ = self.raw.device_wait_idle();
            ManuallyDrop::drop(&mut self.allocator);
            self.raw.destroy_command_pool(*self.command_pool.get_mut().expect("pool lock poisoned"), None);
            self.raw.destroy_device(None);
            if let Some((loader, surface)) = self.surface.take() {
                loader.destroy_surface(surface, None);
            }
            if let Some((loader, messenger)) = self.debug.take() {
                loader.destroy_debug_utils_messenger(messenger, None);
            }
            self.instance.destroy_instance(None);
        }
    }
}
