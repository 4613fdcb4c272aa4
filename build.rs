//! Names the code that computes the answers: a hash of the sources of the service and its
//! crates and of `Cargo.lock`, as `REFLECTANCE_SOURCE_HASH`. An answer's ETag
//! (`src/cache.rs`) includes it, so a build whose code could compute a different table never
//! reuses an older build's ETag for it, with or without a version bump.

use std::fs;
use std::path::{Path, PathBuf};

/// What the answers depend on: the sources and the locked dependency versions.
const INPUTS: &[&str] = &["src", "crates/brdf/src", "crates/plot/src", "Cargo.lock"];

fn main() {
    let mut files = Vec::new();
    for input in INPUTS {
        println!("cargo:rerun-if-changed={input}");
        collect(Path::new(input), &mut files);
    }
    files.sort();
    // FNV-1a (64 bits) over each file's path and contents: stable across builds and
    // toolchains, which std's hasher does not promise.
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    let mut feed = |bytes: &[u8]| {
        for &b in bytes {
            hash ^= u64::from(b);
            hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    for file in &files {
        feed(file.to_string_lossy().as_bytes());
        feed(&[0]);
        feed(&fs::read(file).unwrap_or_default());
        feed(&[0]);
    }
    println!("cargo:rustc-env=REFLECTANCE_SOURCE_HASH={hash:016x}");
}

/// Every file under `path` (or `path` itself).
fn collect(path: &Path, files: &mut Vec<PathBuf>) {
    if path.is_file() {
        files.push(path.to_path_buf());
        return;
    }
    let Ok(entries) = fs::read_dir(path) else {
        return;
    };
    for entry in entries.flatten() {
        collect(&entry.path(), files);
    }
}
