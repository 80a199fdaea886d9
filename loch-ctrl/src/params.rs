//! The walking parameters as command-line options, shared by `plan`, `walk` and `demo`: one
//! `--<flag>` per [`WalkParam`], its help and value from loch-params' table.

use loch_gait::WalkParams;
use loch_msg::WalkParam;

/// Each walking parameter as an option; what is not given keeps the configured value.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WalkParamArgs {
    given: [Option<f64>; WalkParam::ALL.len()],
}

impl WalkParamArgs {
    /// The value given for `param`, if any.
    #[must_use]
    pub fn get(&self, param: WalkParam) -> Option<f64> {
        self.given[param.index()]
    }

    /// The options given, in the order of [`WalkParam::ALL`].
    #[must_use]
    pub fn given(&self) -> [(WalkParam, Option<f64>); WalkParam::ALL.len()] {
        WalkParam::ALL.map(|p| (p, self.get(p)))
    }

    /// `p` with every option given.
    #[must_use]
    pub fn apply(&self, mut p: WalkParams) -> WalkParams {
        for (param, value) in self.given() {
            if let Some(v) = value {
                *p.get_mut(param) = v;
            }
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
                self.given[p.index()] = Some(*v);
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
                    .value_parser(clap::value_parser!(f64))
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
            let cli = Cli::try_parse_from(["x", flag.as_str(), "-0.25"]).unwrap();
            assert_eq!(cli.params.get(p), Some(-0.25), "{flag}");
            let applied = cli.params.apply(WalkParams::default());
            for q in WalkParam::ALL {
                let want = if q == p { -0.25 } else { WalkParams::default().get(q) };
                assert_eq!(applied.get(q).to_bits(), want.to_bits(), "{flag}: {q}");
            }
        }
        let e = Cli::try_parse_from(["x", "--ssp", "slow"]).unwrap_err().to_string();
        assert!(e.contains("--ssp") && e.contains("slow"), "{e}");
        assert_eq!(Cli::try_parse_from(["x"]).unwrap().params, WalkParamArgs::default());
    }
}
