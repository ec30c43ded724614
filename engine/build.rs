//! Emits `shaders/constants.wgsl` as Rust constants, so that the CPU and GPU models share one
//! source for every coefficient and identifier (`include!`d by `src/constants.rs`).

use std::{env, fs, path::PathBuf};

fn main() {
    let source_path = PathBuf::from(env::var("CARGO_MANIFEST_DIR").unwrap()).join("../shaders/constants.wgsl");
    println!("cargo:rerun-if-changed={}", source_path.display());
    let source = fs::read_to_string(&source_path).expect("read shaders/constants.wgsl");
    let mut out = String::new();
    for (n, line) in source.lines().enumerate() {
        let line = line.trim();
        let Some(rest) = line.strip_prefix("const ") else { continue };
        let parse = || -> Option<String> {
            let (name, rest) = rest.split_once(':')?;
            let (ty, value) = rest.split_once('=')?;
            let value = value.trim().strip_suffix(';')?.trim();
            let (rust_ty, value) = match ty.trim() {
                "f32" => ("f64", value.to_string()),
                "u32" => ("u32", value.strip_suffix('u').unwrap_or(value).to_string()),
                _ => return None,
            };
            Some(format!("pub const {}: {} = {};\n", name.trim(), rust_ty, value))
        };
        match parse() {
            Some(item) => out.push_str(&item),
            None => panic!("shaders/constants.wgsl:{}: expected `const NAME: f32|u32 = VALUE;`", n + 1),
        }
    }
    let dest = PathBuf::from(env::var("OUT_DIR").unwrap()).join("constants.rs");
    fs::write(dest, out).expect("write constants.rs");
}
