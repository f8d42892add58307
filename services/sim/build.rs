//! Bakes the MuJoCo library directory into the rpath of this package's binaries and test
//! binaries, so they run without LD_LIBRARY_PATH. A dependency's build script cannot do this for
//! us (mujoco-rs only adds the link search path). Only `sim` targets link MuJoCo.

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    match std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        Ok(dir) if !dir.is_empty() => {
            println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
        }
        _ => {
            println!(
                "cargo::warning=MUJOCO_DYNAMIC_LINK_DIR is not set (see .cargo/config.toml); \
                 run scripts/fetch-mujoco.sh"
            );
        }
    }
}
