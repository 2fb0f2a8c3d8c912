// Embeds the directory semsafe-sys linked libsemsafe from as a run path of this crate's tests
// and examples, so that `cargo test` runs without LD_LIBRARY_PATH.
fn main() {
    if let Ok(dir) = std::env::var("DEP_SEMSAFE_LIB_DIR") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
