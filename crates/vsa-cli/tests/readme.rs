//! The README's shell examples run as written on a fresh checkout: a bare `vsa` command comes
//! only after the block that installs it (`cargo install --path crates/vsa-cli`); before that,
//! commands use `cargo run … --bin vsa --`.

use std::path::Path;

#[test]
fn bare_vsa_commands_come_after_the_install_step() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../README.md");
    let text = std::fs::read_to_string(&path).expect("README.md");
    let mut in_sh = false;
    let mut installed = false;
    let mut bare = 0;
    for (n, line) in text.lines().enumerate() {
        let t = line.trim();
        if t.starts_with("```") {
            in_sh = !in_sh && t.trim_start_matches('`').starts_with("sh");
            continue;
        }
        if !in_sh {
            continue;
        }
        if t.starts_with("cargo install --path crates/vsa-cli") {
            installed = true;
        }
        if t.starts_with("vsa ") {
            bare += 1;
            assert!(
                installed,
                "README.md line {}: `{t}` uses `vsa` before any `cargo install --path crates/vsa-cli`",
                n + 1
            );
        }
    }
    assert!(
        bare > 0,
        "no bare `vsa` command found: the check looked at nothing"
    );
}
