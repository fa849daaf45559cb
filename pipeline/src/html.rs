//! What the pipeline's HTML pages share: their style, escaping, and the media folder beside a
//! page that holds every image and sound it shows, so that a page's folder stands alone.

use anyhow::{Context, Result};
use std::path::Path;

/// The pages' style sheet, inline so that a page loads nothing else.
pub const STYLE: &str = "<style>body{font-family:sans-serif;max-width:1200px;margin:2em auto;line-height:1.4}table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}td:first-child,th:first-child{text-align:left}img{max-width:100%}.no{color:#a00}.yes{color:#070}pre{background:#f4f4f4;padding:1em;overflow:auto}td,code{overflow-wrap:anywhere}.rollout{display:flex;flex-wrap:wrap;gap:10px;margin:1em 0}.rollout figure{margin:0;width:285px}.rollout figure img,.rollout audio{width:100%}.rollout figcaption{margin-bottom:4px}.tables{display:flex;flex-wrap:wrap;gap:0 24px}caption{font-weight:bold;text-align:left}</style>";

pub use aurl_learn::eval::tables::sig3;

/// `s` as HTML text or an attribute's value.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Copies `from` into the report's media folder as `name`; the page's relative path.
pub fn media(dir: &Path, from: &Path, name: &str) -> Result<String> {
    let to = dir.join("media").join(name);
    std::fs::copy(from, &to)
        .with_context(|| format!("copying {} into the report", from.display()))?;
    Ok(format!("media/{name}"))
}
