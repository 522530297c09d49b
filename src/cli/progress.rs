//! Progress on stderr for long steps: a spinner with the stage name and its elapsed time,
//! hidden when stderr is not a terminal or with `--quiet`.

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::time::Duration;

pub struct Stage(Option<ProgressBar>);

impl Stage {
    pub fn start(name: &str, quiet: bool) -> Self {
        if quiet || !std::io::stderr().is_terminal() {
            return Stage(None);
        }
        let bar = ProgressBar::new_spinner();
        if let Ok(style) = ProgressStyle::with_template("{spinner} {msg} {elapsed}") {
            bar.set_style(style);
        }
        bar.set_message(name.to_string());
        bar.enable_steady_tick(Duration::from_millis(120));
        Stage(Some(bar))
    }
    pub fn finish(self) {
        if let Some(bar) = self.0 {
            bar.finish_and_clear();
        }
    }
}
