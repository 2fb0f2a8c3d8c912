// Finds libsemsafe: $SEMSAFE_LIB_DIR (a directory holding libsemsafe.so), else `pkg-config
// semsafe` (an installed package), else the system linker path. No crates, no network.
use std::process::Command;

fn main() {
    println!("cargo:rerun-if-env-changed=SEMSAFE_LIB_DIR");
    println!("cargo:rerun-if-env-changed=PKG_CONFIG_PATH");
    if let Ok(dir) = std::env::var("SEMSAFE_LIB_DIR") {
        println!("cargo:rustc-link-search=native={dir}");
        // tests and examples run from the build tree: embed the directory as a run path
        println!("cargo:rustc-link-arg=-Wl,-rpath,{dir}");
        println!("cargo:lib_dir={dir}"); // DEP_SEMSAFE_LIB_DIR for dependents (run paths of their tests)
    } else if let Ok(out) = Command::new("pkg-config").args(["--libs-only-L", "semsafe"]).output() {
        if out.status.success() {
            for flag in String::from_utf8_lossy(&out.stdout).split_whitespace() {
                if let Some(dir) = flag.strip_prefix("-L") {
                    println!("cargo:rustc-link-search=native={dir}");
                    println!("cargo:rustc-link-arg=-Wl,-rpath,{dir}");
                    println!("cargo:lib_dir={dir}");
                }
            }
        }
    }
    println!("cargo:rustc-link-lib=dylib=semsafe");
}
