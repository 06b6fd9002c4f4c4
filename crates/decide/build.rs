//! Enables the AVX-512 successor kernel (`cfg(rtqmdp_avx512)`) when the compiler has the
//! AVX-512 intrinsics (stable since Rust 1.89; the workspace supports older compilers).

fn main() {
    println!("cargo::rustc-check-cfg=cfg(rtqmdp_avx512)");
    println!("cargo::rerun-if-changed=build.rs");
    let rustc = std::env::var_os("RUSTC").unwrap_or_else(|| "rustc".into());
    let minor = std::process::Command::new(rustc)
        .arg("--version")
        .output()
        .ok()
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .and_then(|v| v.split_whitespace().nth(1).and_then(|s| s.split('.').nth(1)).and_then(|m| m.parse::<u32>().ok()));
    if minor.is_some_and(|m| m >= 89) {
        println!("cargo::rustc-cfg=rtqmdp_avx512");
    }
}
