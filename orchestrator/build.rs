//! With the `single-process` feature the `stairdog` binary links MuJoCo (the simulator runs as
//! one of its threads): bake the library directory into its rpath, as services/sim/build.rs
//! does for the sim's own binaries.

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if std::env::var_os("CARGO_FEATURE_SINGLE_PROCESS").is_none() {
        return;
    }
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR")
        && !dir.is_empty()
    {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
