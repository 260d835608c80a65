//! `cargo bench -p packaging`: the same figures as `smafmu bench`, on the FMUs in dist/
//! (run `smafmu build` first).

fn main() {
    let root = packaging::package::workspace_root();
    let work = std::env::temp_dir().join(format!("smafmu-cargo-bench-{}", std::process::id()));
    match packaging::bench::run(&root.join("dist"), &work) {
        Ok(f) => packaging::bench::print(&f),
        Err(e) => {
            eprintln!(
                "bench: {e} (build the FMUs first: cargo run --release -p packaging -- build)"
            );
            std::process::exit(1);
        }
    }
    let _ = std::fs::remove_dir_all(&work);
}
