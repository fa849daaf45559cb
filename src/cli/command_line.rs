//! The command line that remakes a result by hand: what the protocol's report prints beside
//! each stage, built from the stage's own configuration by the command that parses it (each
//! command's module says which of its flags a configuration sets), so that the printed line
//! and the flags cannot drift apart (their tests parse the lines back).

use serde::Serialize;
use std::path::Path;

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
}
