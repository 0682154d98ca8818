//! Makes this crate's binaries load the libpython the `spinup` library was built against.
//!
//! The library's build script (`../build.rs`) exports that directory through Cargo's
//! `links = "spinup-python"` mechanism; here it becomes an rpath of every binary.

fn main() {
    if let Ok(dir) = std::env::var("DEP_SPINUP_PYTHON_RPATH") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
