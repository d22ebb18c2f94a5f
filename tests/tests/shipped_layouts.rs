//! The layout files in `config/sensors/` are valid and are what their generators make.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use stretchcap_sensor::Layout;

#[test]
fn shipped_layout_files_parse_and_match_their_generators() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/sensors");
    for (file, spec) in stretchcap_sensor::generate::shipped() {
        let path = dir.join(file);
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let layout = Layout::from_toml(&text, file).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            layout.spec, spec,
            "{file} differs from its generator: run `cargo run --release -p stretchcap-tests --bin gen-layouts`"
        );
        assert_eq!(text, stretchcap_tests::layout_file_text(&spec).unwrap());
    }
}
