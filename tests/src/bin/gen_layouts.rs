//! Writes the shipped layouts (`config/sensors/*.toml`) from their generators in
//! `sensor/src/generate.rs`. Run from the repository root:
//! `cargo run --release -p stretchcap-tests --bin gen-layouts`.

use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/sensors");
    std::fs::create_dir_all(&dir)?;
    for (file, spec) in stretchcap_sensor::generate::shipped() {
        let text = stretchcap_tests::layout_file_text(&spec)?;
        std::fs::write(dir.join(file), text)?;
        println!("wrote config/sensors/{file}");
    }
    Ok(())
}
