//! Compiles the C transcriptions at -O2 (a typical C build) with the platform's libm.

fn main() {
    let dir = "../packaging/benches/c";
    let files = ["anftsmc.c", "plant.c"];
    let mut b = cc::Build::new();
    b.std("c99")
        .opt_level(2)
        // ISO C already forbids contracting a*b+c into an FMA; say it for any compiler
        // mode, as Rust never contracts and the agreement test compares to 1e-9.
        .flag_if_supported("-ffp-contract=off")
        .warnings(true)
        .extra_warnings(true)
        .flag_if_supported("-Wpedantic")
        .warnings_into_errors(true);
    for f in files {
        let path = format!("{dir}/{f}");
        println!("cargo:rerun-if-changed={path}");
        b.file(path);
    }
    b.compile("cbench");
    if std::env::var("CARGO_CFG_TARGET_OS").as_deref() != Ok("windows") {
        println!("cargo:rustc-link-lib=m");
    }
}
