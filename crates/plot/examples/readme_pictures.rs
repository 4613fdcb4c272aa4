//! Writes the README's pictures from the repository root:
//!
//! ```text
//! cargo run -p plot --release --example readme_pictures
//! ```
//!
//! - `docs/pictures/lobes_45deg.svg`: the ten models' lobes at θi = 45°, defaults, one panel
//!   each (linear polar axes);
//! - `docs/pictures/dfg_default.svg`: the default DFG table (`{"kind": "dfg", "model":
//!   "cook_torrance"}` of `/v1/lut`).
//!
//! The bytes depend only on the requests below, so re-running it changes nothing unless the
//! models or the drawing changed.

use std::path::Path;
use std::sync::atomic::AtomicBool;

fn write(request: &str, path: &str) -> Result<(), String> {
    let request: plot::PlotRequest =
        serde_json::from_str(request).map_err(|e| format!("{path}: {e}"))?;
    let job = request.validate().map_err(|errors| {
        let list: Vec<String> = errors
            .iter()
            .map(|e| format!("{}: {}", e.pointer, e.detail))
            .collect();
        format!("{path}: {}", list.join("; "))
    })?;
    let bytes = job
        .render(plot::ImageFormat::Svg, &AtomicBool::new(false))
        .map_err(|e| format!("{path}: {e}"))?;
    let path = Path::new(path);
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    std::fs::write(path, &bytes).map_err(|e| format!("{}: {e}", path.display()))?;
    println!("wrote {} ({} bytes)", path.display(), bytes.len());
    Ok(())
}

fn main() -> Result<(), String> {
    let layers: Vec<String> = brdf::models::MODELS
        .iter()
        .map(|m| format!("{{\"model\": \"{}\"}}", m.info().name))
        .collect();
    let lobes = format!(
        "{{\"view\": \"lobe\", \"layers\": [{}], \"arrange\": \"panels\", \
         \"theta_i\": [0.7853981633974483]}}",
        layers.join(", ")
    );
    write(&lobes, "docs/pictures/lobes_45deg.svg")?;
    write(
        r#"{"view": "lut", "lut": {"kind": "dfg", "model": "cook_torrance"}}"#,
        "docs/pictures/dfg_default.svg",
    )
}
