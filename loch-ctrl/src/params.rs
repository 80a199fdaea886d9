//! The walking parameters as command-line options, shared by `plan` and `walk`.

use loch_gait::WalkParams;
use loch_msg::WalkParam;

/// Each walking parameter as an option; what is not given keeps the configured value.
#[derive(Debug, Clone, Copy, Default, clap::Args)]
pub struct WalkParamArgs {
    /// Step length l_s (m).
    #[arg(long, allow_hyphen_values = true)]
    pub step_length: Option<f64>,
    /// Step width w_s (m).
    #[arg(long, allow_hyphen_values = true)]
    pub step_width: Option<f64>,
    /// Step height h_s (m).
    #[arg(long, allow_hyphen_values = true)]
    pub step_height: Option<f64>,
    /// Pelvis height h_p above the base ankle (m).
    #[arg(long, allow_hyphen_values = true)]
    pub pelvis_height: Option<f64>,
    /// Pelvis lateral offset m_p at mid single support (m).
    #[arg(long, allow_hyphen_values = true)]
    pub pelvis_lateral: Option<f64>,
    /// Single support time (s).
    #[arg(long, allow_hyphen_values = true)]
    pub ssp: Option<f64>,
    /// Double support time (s).
    #[arg(long, allow_hyphen_values = true)]
    pub dsp: Option<f64>,
    /// Turn per step (rad), positive to the left.
    #[arg(long, allow_hyphen_values = true)]
    pub turn: Option<f64>,
}

impl WalkParamArgs {
    /// The options given, in the order of [`WalkParam::ALL`].
    #[must_use]
    pub fn given(&self) -> [(WalkParam, Option<f64>); 8] {
        let v = [
            self.step_length,
            self.step_width,
            self.step_height,
            self.pelvis_height,
            self.pelvis_lateral,
            self.ssp,
            self.dsp,
            self.turn,
        ];
        std::array::from_fn(|k| (WalkParam::ALL[k], v[k]))
    }

    /// `p` with every option given.
    #[must_use]
    pub fn apply(&self, mut p: WalkParams) -> WalkParams {
        let fields = p.values_mut();
        for ((_, value), field) in self.given().into_iter().zip(fields) {
            if let Some(v) = value {
                *field = v;
            }
        }
        p
    }
}
