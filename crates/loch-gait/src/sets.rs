//! The collection of allowed parameter sets found by the offline search (Section III.C), from
//! which the on-line planner picks the set for a requested step.

use crate::params::WalkParams;
use serde::{Deserialize, Serialize};

/// One allowed parameter set with its evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParamSet {
    /// J1 + J2 + J3 + J4 over one steady cycle (m² s).
    pub cost_m2_s: f64,
    /// Smallest ZMP margin over a whole walk with this set, start and stop included (m).
    pub min_margin_m: f64,
    /// The parameters.
    pub params: WalkParams,
}

/// The file `configs/gait_sets.toml`: `[[set]]` tables.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ParamSets {
    /// The sets, in the order the search wrote them.
    #[serde(default, rename = "set")]
    pub sets: Vec<ParamSet>,
}

impl ParamSets {
    /// The set closest to a requested step length and turn (turn weighted as 0.5 m per rad).
    #[must_use]
    pub fn nearest(&self, step_length_m: f64, turn_rad: f64) -> Option<&ParamSet> {
        let d = |s: &ParamSet| {
            (s.params.step_length_m - step_length_m).abs() + 0.5 * (s.params.turn_rad - turn_rad).abs()
        };
        self.sets.iter().filter(|s| d(s).is_finite()).min_by(|a, b| d(a).total_cmp(&d(b)))
    }
}

impl ParamSets {
    /// The parameters the on-line planner uses for a request: the step length, width, height
    /// and turn asked for, with the pelvis offset, pelvis height and phase times of the
    /// nearest allowed set. Without sets, the request as it is.
    #[must_use]
    pub fn choose(&self, requested: &WalkParams) -> WalkParams {
        match self.nearest(requested.step_length_m, requested.turn_rad) {
            Some(set) => WalkParams {
                pelvis_lateral_m: set.params.pelvis_lateral_m,
                pelvis_height_m: set.params.pelvis_height_m,
                ssp_s: set.params.ssp_s,
                dsp_s: set.params.dsp_s,
                ..*requested
            },
            None => *requested,
        }
    }
}

impl ParamSets {
    /// For a walk refused as not stable: the parameters of the nearest set that differ from
    /// `requested`, as the options to type (four decimals, within any set's margin), if
    /// `accept` takes the walk with them: "try --ssp 0.9 --dsp 0.7 (or add --from-sets
    /// configs/gait_sets.toml)".
    pub fn suggest(
        &self,
        requested: &WalkParams,
        mut accept: impl FnMut(&WalkParams) -> bool,
    ) -> Option<String> {
        let chosen = self.choose(requested);
        let mut tried = *requested;
        let mut hint = String::from("try");
        for param in crate::WalkParam::ALL {
            let new = chosen.get(param);
            if new != requested.get(param) {
                let field = tried.get_mut(param);
                *field = (new * 1e4).round() / 1e4;
                hint.push_str(&format!(" --{} {}", param.flag(), *field));
            }
        }
        (tried != *requested && accept(&tried))
            .then(|| format!("{hint} (or add --from-sets configs/gait_sets.toml)"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_step_length() {
        let set = |l: f64, m: f64| ParamSet {
            cost_m2_s: 0.0,
            min_margin_m: 0.05,
            params: WalkParams { step_length_m: l, pelvis_lateral_m: m, ..WalkParams::default() },
        };
        let sets = ParamSets { sets: vec![set(0.1, 0.01), set(0.2, 0.02), set(0.3, 0.03)] };
        assert_eq!(sets.nearest(0.24, 0.0).map(|s| s.params.pelvis_lateral_m), Some(0.02));
        assert_eq!(sets.nearest(0.9, 0.0).map(|s| s.params.pelvis_lateral_m), Some(0.03));
        assert!(ParamSets::default().nearest(0.1, 0.0).is_none());
        let chosen =
            sets.choose(&WalkParams { step_length_m: 0.27, step_height_m: 0.05, ..WalkParams::default() });
        assert_eq!((chosen.step_length_m, chosen.step_height_m, chosen.pelvis_lateral_m), (0.27, 0.05, 0.03));
        let text = toml::to_string(&sets).expect("toml");
        assert!(text.contains("[[set]]") && text.contains("[set.params]"), "{text}");
        assert_eq!(toml::from_str::<ParamSets>(&text).expect("reads back"), sets);
    }
}
