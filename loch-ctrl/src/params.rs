//! The walking parameters as command-line options, shared by `plan`, `walk` and `demo`: one
//! `--<flag>` per [`WalkParam`], its help and value from loch-params' table.

use loch_gait::WalkParams;
use loch_msg::{ParamChanges, WalkParam};

/// Each walking parameter as an option; what is not given keeps the configured value. A value
/// outside the parameter's wire range is refused as the options are read, naming the option,
/// the value and the range.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WalkParamArgs {
    given: ParamChanges,
}

impl WalkParamArgs {
    /// The value given for `param`, if any.
    #[must_use]
    pub fn get(&self, param: WalkParam) -> Option<f64> {
        self.given.get(param)
    }

    /// The options given.
    #[must_use]
    pub fn changes(&self) -> ParamChanges {
        self.given
    }

    /// `p` with every option given.
    #[must_use]
    pub fn apply(&self, mut p: WalkParams) -> WalkParams {
        for (param, v) in self.given.given() {
            *p.get_mut(param) = v;
        }
        p
    }
}

impl clap::FromArgMatches for WalkParamArgs {
    fn from_arg_matches(matches: &clap::ArgMatches) -> Result<Self, clap::Error> {
        let mut args = Self::default();
        args.update_from_arg_matches(matches)?;
        Ok(args)
    }

    fn update_from_arg_matches(&mut self, matches: &clap::ArgMatches) -> Result<(), clap::Error> {
        for p in WalkParam::ALL {
            if let Some(v) = matches.get_one::<f64>(p.flag()) {
                self.given = self
                    .given
                    .with(p, *v)
                    .map_err(|e| clap::Error::raw(clap::error::ErrorKind::ValueValidation, e))?;
            }
        }
        Ok(())
    }
}

impl clap::Args for WalkParamArgs {
    fn augment_args(cmd: clap::Command) -> clap::Command {
        WalkParam::ALL.into_iter().fold(cmd, |cmd, p| {
            cmd.arg(
                clap::Arg::new(p.flag())
                    .long(p.flag())
                    .value_name(p.unit())
                    .value_parser(move |text: &str| -> Result<f64, String> {
                        let v: f64 = text.parse().map_err(|e| format!("{e}"))?;
                        p.check(v).map_err(|e| e.to_string())
                    })
                    .allow_hyphen_values(true)
                    .help(format!("{} ({})", p.description(), p.unit())),
            )
        })
    }

    fn augment_args_for_update(cmd: clap::Command) -> clap::Command {
        Self::augment_args(cmd)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Cli {
        #[command(flatten)]
        params: WalkParamArgs,
    }

    #[test]
    fn every_parameter_is_an_option_and_the_rest_keep_their_value() {
        for p in WalkParam::ALL {
            let flag = format!("--{}", p.flag());
            let (lo, hi) = p.wire_range();
            let value = lo + 0.25 * (hi - lo);
            let cli = Cli::try_parse_from(["x", flag.as_str(), &value.to_string()]).unwrap();
            assert_eq!(cli.params.get(p), Some(value), "{flag}");
            let applied = cli.params.apply(WalkParams::default());
            for q in WalkParam::ALL {
                let want = if q == p { value } else { WalkParams::default().get(q) };
                assert_eq!(applied.get(q).to_bits(), want.to_bits(), "{flag}: {q}");
            }
            // Outside the range: refused as the options are read, naming option, value, range.
            let e =
                Cli::try_parse_from(["x", flag.as_str(), &(hi + 1.0).to_string()]).unwrap_err().to_string();
            assert!(e.contains(&flag) && e.contains(&format!("{} = {}", p.name(), hi + 1.0)), "{e}");
            assert!(e.contains(&format!("[{lo}, {hi}]")), "{e}");
        }
        let e = Cli::try_parse_from(["x", "--ssp", "slow"]).unwrap_err().to_string();
        assert!(e.contains("--ssp") && e.contains("slow"), "{e}");
        let e = Cli::try_parse_from(["x", "--step-length", "-0.1"]).unwrap_err().to_string();
        assert!(e.contains("step_length_m = -0.1 m is outside [0, 1] m"), "{e}");
        assert_eq!(Cli::try_parse_from(["x"]).unwrap().params, WalkParamArgs::default());
    }
}
