//! The command line that remakes a result by hand: what the protocol's report prints beside
//! each stage, built from the stage's own configuration by the command that parses it (each
//! command's module says which of its flags a configuration sets), so that the printed line
//! and the flags cannot drift apart (their tests parse the lines back).

use aurl_learn::collect::Plan;
use aurl_learn::eval::rollout::RolloutPlan;
use aurl_learn::eval::search::SearchPlan;
use aurl_learn::train::run::config::PretrainConfig;
use aurl_learn::train::run::evaluate::EvalConfig;
use aurl_pipeline::protocol::StageCommands;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// An `aurl` command line, word by word.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CommandLine {
    words: Vec<String>,
}

impl CommandLine {
    /// `aurl` and its subcommand's words (`["dataset", "split"]`).
    pub fn aurl(subcommand: &[&str]) -> Self {
        let mut words = vec!["aurl".to_string()];
        words.extend(subcommand.iter().map(|w| w.to_string()));
        CommandLine { words }
    }

    /// A positional word.
    pub fn word(mut self, word: impl ToString) -> Self {
        self.words.push(word.to_string());
        self
    }

    /// `--name value`.
    pub fn arg(mut self, name: &str, value: impl ToString) -> Self {
        self.words.push(format!("--{name}"));
        self.words.push(value.to_string());
        self
    }

    pub fn path(self, name: &str, path: &Path) -> Self {
        self.arg(name, path.display())
    }

    /// `--name value` where `value` is not the command's default.
    pub fn changed<T: PartialEq + ToString>(self, name: &str, value: T, default: T) -> Self {
        if value == default {
            self
        } else {
            self.arg(name, value)
        }
    }

    /// `--name`, where `on`.
    pub fn switch(mut self, name: &str, on: bool) -> Self {
        if on {
            self.words.push(format!("--{name}"));
        }
        self
    }

    /// Its words, `aurl` first (what the tests parse back).
    #[cfg(test)]
    pub fn words(&self) -> &[String] {
        &self.words
    }
}

/// Quoted for a POSIX shell where a word needs it (a path with a space).
impl std::fmt::Display for CommandLine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let quoted =
            shlex::try_join(self.words.iter().map(String::as_str)).map_err(|_| std::fmt::Error)?;
        f.write_str(&quoted)
    }
}

/// The protocol's stages in `aurl`'s words, each written by the module whose parser reads it.
pub struct AurlCommands;

impl StageCommands for AurlCommands {
    fn collect(&self, plan: &Plan, out: &Path) -> String {
        super::collect::command_line(plan, out).to_string()
    }

    fn split(&self, dataset: &Path, test_actions: usize, seed: u64) -> String {
        super::dataset::split_command_line(dataset, test_actions, seed).to_string()
    }

    fn pretrain(&self, config: &PretrainConfig, run: &Path) -> String {
        super::pretrain::command_line(config, run).to_string()
    }

    fn evaluate(&self, config: &EvalConfig, out: &Path) -> String {
        super::evaluate::command_line(config, out).to_string()
    }

    fn search(&self, plan: &SearchPlan) -> String {
        super::search::command_line(plan).to_string()
    }

    fn rollout(&self, plan: &RolloutPlan, methods: &[(String, PathBuf)]) -> String {
        super::rollout::command_line(plan, methods).to_string()
    }
}

/// A setting's name as its flag takes it: the kebab-case name its serde form has (each of
/// these types parses the same names).
pub fn kebab<T: Serialize>(value: &T) -> String {
    match serde_json::to_value(value) {
        Ok(serde_json::Value::String(s)) => s,
        other => panic!("{other:?}: not a unit variant"),
    }
}

/// `line` parsed as its command's arguments `A` would be, after `aurl` and the `subcommand`
/// words that select `A` (a positional word after them stays).
#[cfg(test)]
pub fn parse<A: clap::Args + clap::FromArgMatches>(line: &CommandLine, subcommand: usize) -> A {
    let words =
        std::iter::once("aurl").chain(line.words()[1 + subcommand..].iter().map(String::as_str));
    let matches = A::augment_args(clap::Command::new("aurl"))
        .try_get_matches_from(words)
        .unwrap_or_else(|e| panic!("{line}: {e}"));
    A::from_arg_matches(&matches).unwrap_or_else(|e| panic!("{line}: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn words_that_need_quotes_get_them_and_defaults_are_left_out() {
        let line = CommandLine::aurl(&["probe"])
            .path("run", Path::new("/runs/my run"))
            .changed("epochs", 100, 100)
            .changed("batch", 64, 1024)
            .switch("finetune", true)
            .switch("random-encoder", false);
        assert_eq!(
            line.to_string(),
            "aurl probe --run '/runs/my run' --batch 64 --finetune"
        );
        assert_eq!(kebab(&aurl_learn::train::views::Variant::Aa), "aa");
    }

    /// What the report prints beside each training stage makes that stage's configuration:
    /// parsed by the commands' own parsers, at both scales, for every pretraining, row and
    /// data size.
    #[test]
    fn each_training_stages_command_parses_back_to_its_configuration() {
        use super::super::evaluate::{BaselineArgs, ProbeArgs, SupervisedArgs};
        use super::super::pretrain::PretrainArgs;
        use aurl_pipeline::protocol::{Protocol, Scale};
        let root =
            std::env::temp_dir().join(format!("aurl-protocol-commands-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        std::fs::create_dir_all(root.join("shaking data")).unwrap();
        let root = std::fs::canonicalize(&root).unwrap();
        let data = root.join("shaking data");
        let run_dir = |name: &str| {
            let dir = root.join(name);
            std::fs::create_dir_all(&dir).unwrap();
            dir
        };
        // With the pretrained baselines, whose commands name their weights.
        let weights = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("learn/tests/fixtures/resnet18_reference.pth");
        for scale in [Scale::Demo, Scale::Paper] {
            let protocol = Protocol {
                video_weights: Some(weights.clone()),
                audio_weights: Some(weights.with_file_name("data2vec_tiny")),
                ..Protocol::of(scale)
            }
            .checked()
            .unwrap();
            let (pretrainings, evaluations) =
                protocol.training_configs("shaking", &data, 2, &run_dir);
            assert_eq!(
                pretrainings.len(),
                protocol.variants.len() + protocol.beyond.len()
            );
            for config in pretrainings {
                let line = super::super::pretrain::command_line(&config, &root.join("run"));
                let args: PretrainArgs = parse(&line, 1);
                assert_eq!(args.config().unwrap(), config, "{line}");
            }
            for config in evaluations {
                let line = super::super::evaluate::command_line(&config, &root.join("out"));
                let parsed = match line.words()[1].as_str() {
                    "probe" => parse::<ProbeArgs>(&line, 1).config(),
                    "supervised" => parse::<SupervisedArgs>(&line, 1).config(),
                    "baseline" => parse::<BaselineArgs>(&line, 1).config(),
                    other => panic!("{line}: {other}"),
                };
                assert_eq!(parsed.unwrap(), config, "{line}");
            }
        }
        let _ = std::fs::remove_dir_all(&root);
    }
}
