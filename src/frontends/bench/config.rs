//! The bench's configurations: one estimator each (integrator × light sampler × triangle
//! sampling × MIS heuristic × sampler, where each choice matters), named as the report names
//! them.
use crate::lights::LightSamplerKind;
use crate::render::{Integrator, RenderSettings, RestirMode, RestirSettings, TriangleSampling};
use crate::sampling::mis::MisHeuristic;
use crate::sampling::sobol::SamplerKind;

/// What `--repeats`' gains are relative to: the "power" (NEE by the power sampler, MIS).
pub const DEFAULT_BASELINE: &str = "mis · power · area · power";

/// One configuration of the estimator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Config {
    pub integrator: Integrator,
    pub light_sampler: LightSamplerKind,
    pub triangle_sampling: TriangleSampling,
    pub mis_heuristic: MisHeuristic,
    pub sampler: SamplerKind,
    /// `light_sampler` restir: its weights (ReSTIR's other parameters at their defaults).
    pub restir: RestirMode,
    /// NEE samples per vertex (`light_samples`; 1: no splitting, the label says nothing).
    pub light_samples: u32,
}

/// The NEE splitting the bench measures: `· N=4` configurations beside their N = 1 twins.
pub const SPLIT_LIGHT_SAMPLES: u32 = 4;

impl Config {
    /// The light sampler's name in labels (`restir` says its mode).
    fn light_sampler_label(&self) -> String {
        use crate::cli::keys::value_name;
        match self.light_sampler {
            LightSamplerKind::Restir => format!("restir-{}", value_name(self.restir)),
            ls => value_name(ls),
        }
    }

    /// The configuration's name in the report (`· sobol` marks the Sobol sampler).
    pub fn label(&self) -> String {
        use crate::cli::keys::value_name;
        let estimator: String = match self.integrator {
            Integrator::Bsdf => "bsdf".into(),
            Integrator::Mis => format!(
                "mis · {} · {} · {}",
                self.light_sampler_label(),
                value_name(self.triangle_sampling),
                value_name(self.mis_heuristic)
            ),
            i => format!("{} · {} · {}", i.name(), self.light_sampler_label(), value_name(self.triangle_sampling)),
        };
        let estimator =
            if self.light_samples > 1 { format!("{estimator} · N={}", self.light_samples) } else { estimator };
        match self.sampler {
            SamplerKind::Independent => estimator,
            SamplerKind::Sobol => format!("{estimator} · sobol"),
        }
    }

    /// `base` with this configuration's estimator.
    pub fn settings(&self, base: &RenderSettings) -> RenderSettings {
        RenderSettings {
            integrator: self.integrator,
            light_sampler: self.light_sampler,
            triangle_sampling: self.triangle_sampling,
            mis_heuristic: self.mis_heuristic,
            sampler: self.sampler,
            restir: RestirSettings { mode: self.restir, ..base.restir },
            light_samples: self.light_samples,
            ..base.clone()
        }
    }
}

/// Every configuration where the choice matters (bsdf ignores the light sampler; only mis
/// has a heuristic), each with both samplers; or the quick subset (Sobol for bsdf and the
/// default mis only).
pub fn configs(quick: bool) -> Vec<Config> {
    use LightSamplerKind::{Power, Restir, Tree, Uniform};
    use SamplerKind::{Independent, Sobol};
    use TriangleSampling::{Area, SolidAngle};
    let c = |integrator, light_sampler, triangle_sampling, mis_heuristic, sampler| Config {
        integrator,
        light_sampler,
        triangle_sampling,
        mis_heuristic,
        sampler,
        restir: RestirMode::Unbiased,
        light_samples: 1,
    };
    let biased = |config: Config| Config { restir: RestirMode::Biased, ..config };
    let split = |config: Config| Config { light_samples: SPLIT_LIGHT_SAMPLES, ..config };
    if quick {
        return vec![
            c(Integrator::Bsdf, Power, Area, MisHeuristic::Power, Independent),
            c(Integrator::Nee, Power, Area, MisHeuristic::Power, Independent),
            c(Integrator::NeeBsdf, Power, Area, MisHeuristic::Power, Independent),
            c(Integrator::Mis, Power, Area, MisHeuristic::Power, Independent),
            c(Integrator::Mis, Uniform, Area, MisHeuristic::Power, Independent),
            c(Integrator::Mis, Tree, Area, MisHeuristic::Power, Independent),
            c(Integrator::Mis, Restir, Area, MisHeuristic::Power, Independent),
            biased(c(Integrator::Mis, Restir, Area, MisHeuristic::Power, Independent)),
            c(Integrator::Mis, Power, SolidAngle, MisHeuristic::Power, Independent),
            split(c(Integrator::Mis, Power, Area, MisHeuristic::Power, Independent)),
            c(Integrator::Bsdf, Power, Area, MisHeuristic::Power, Sobol),
            c(Integrator::Mis, Power, Area, MisHeuristic::Power, Sobol),
        ];
    }
    let mut estimators = vec![(Integrator::Bsdf, Power, Area, MisHeuristic::Power)];
    for integrator in [Integrator::Nee, Integrator::NeeBsdf] {
        // (the double-counting nee+bsdf only needs showing once per light sampler kind)
        let samplers: &[LightSamplerKind] =
            if integrator == Integrator::Nee { &[Uniform, Power, Tree] } else { &[Uniform, Power] };
        for &ls in samplers {
            for ts in [Area, SolidAngle] {
                estimators.push((integrator, ls, ts, MisHeuristic::Power));
            }
        }
    }
    for ls in [Uniform, Power, Tree] {
        for ts in [Area, SolidAngle] {
            for h in [MisHeuristic::Power, MisHeuristic::Balance] {
                estimators.push((Integrator::Mis, ls, ts, h));
            }
        }
    }
    let mut all: Vec<Config> = [Independent, Sobol]
        .into_iter()
        .flat_map(|sampler| estimators.iter().map(move |&(i, ls, ts, h)| c(i, ls, ts, h, sampler)))
        .collect();
    // ReSTIR (its candidates and triangle points are its own, so one triangle-sampling mode).
    for sampler in [Independent, Sobol] {
        let unbiased = c(Integrator::Mis, Restir, Area, MisHeuristic::Power, sampler);
        all.extend([unbiased, biased(unbiased)]);
    }
    // NEE splitting where NEE's error dominates: mis with the power sampler and the tree.
    for sampler in [Independent, Sobol] {
        for ls in [Power, Tree] {
            all.push(split(c(Integrator::Mis, ls, Area, MisHeuristic::Power, sampler)));
        }
    }
    all
}

/// `configs(quick)` narrowed to the labels containing one of `wanted` (`--configs`); `bsdf`
/// always stays, since efficiencies are relative to it.
pub fn filtered(quick: bool, wanted: Option<&[String]>) -> Vec<Config> {
    let mut all = configs(quick);
    if let Some(wanted) = wanted {
        all.retain(|c| c.label() == "bsdf" || wanted.iter().any(|w| c.label().contains(w.as_str())));
    }
    all
}

/// One configuration named by `item`: its label exactly (among all configurations), else the
/// one label of the quick set containing it (`mis · tree` is `mis · tree · area · power`).
/// The inspector's `--race` names its racers this way.
pub fn resolve(item: &str) -> Result<Config, String> {
    let item = item.trim();
    if let Some(c) = configs(false).into_iter().find(|c| c.label() == item) {
        return Ok(c);
    }
    let matches: Vec<Config> = configs(true).into_iter().filter(|c| c.label().contains(item)).collect();
    match matches.as_slice() {
        [one] => Ok(*one),
        [] => Err(format!(
            "'{item}' names no configuration (labels as the bench report writes them, e.g. '{}')",
            configs(true).iter().map(Config::label).collect::<Vec<_>>().join("', '")
        )),
        many => Err(format!(
            "'{item}' is part of {} labels ({}): give more of one",
            many.len(),
            many.iter().map(Config::label).collect::<Vec<_>>().join(", ")
        )),
    }
}

/// The estimator keys of a settings file for `config` (docs/settings.md): what
/// `--write-settings` writes, so the winner applies to any render of the scene without
/// touching its size, camera or sample count.
pub fn settings_lines(config: &Config) -> Vec<String> {
    use crate::cli::keys::value_name;
    let mut lines = vec![
        format!("integrator = \"{}\"", config.integrator.name()),
        format!("light_sampler = \"{}\"", value_name(config.light_sampler)),
        format!("triangle_sampling = \"{}\"", value_name(config.triangle_sampling)),
        format!("mis_heuristic = \"{}\"", value_name(config.mis_heuristic)),
        format!("sampler = \"{}\"", value_name(config.sampler)),
    ];
    if config.light_sampler == LightSamplerKind::Restir {
        lines.push(format!("restir_mode = \"{}\"", value_name(config.restir)));
    }
    lines.push(format!("light_samples = {}", config.light_samples));
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn configurations_resolve_by_label_or_a_unique_part_of_one() {
        for c in configs(false) {
            assert_eq!(resolve(&c.label()), Ok(c), "{}", c.label());
        }
        assert_eq!(resolve(" mis · tree ").map(|c| c.label()), Ok("mis · tree · area · power".to_string()));
        assert_eq!(resolve("bsdf").map(|c| c.label()), Ok("bsdf".to_string()));
        let e = resolve("mis · power").unwrap_err();
        assert!(e.contains("part of") && e.contains("mis · power · solid-angle · power"), "{e}");
        assert!(resolve("whitted").unwrap_err().contains("names no configuration"));
    }
}
