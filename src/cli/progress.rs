//! The commands' progress bars for counted work (episodes, desired sounds): one look, with the
//! rate and the time left, for every command.

use indicatif::{ProgressBar, ProgressStyle};

/// A bar counting `unit` for `what`; its length comes with the first report.
pub fn counter(what: &str, unit: &str) -> ProgressBar {
    let template =
        format!("{{prefix}} [{{bar:40}}] {{pos}}/{{len}} {unit}, {{per_sec}}, ETA {{eta}}");
    let bar = ProgressBar::new(0).with_style(
        ProgressStyle::with_template(&template)
            .expect("the template is valid")
            .progress_chars("=> "),
    );
    bar.set_prefix(what.to_string());
    bar
}

/// The `(done, total)` report that the library's long jobs make, shown on `bar`.
pub fn reporter(bar: &ProgressBar) -> impl Fn(usize, usize) + Sync + '_ {
    move |done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    }
}
