//! Compiles the variadic C logger the host hands to fmi2Instantiate (c/logger.c).
fn main() {
    println!("cargo:rerun-if-changed=c/logger.c");
    cc::Build::new()
        .file("c/logger.c")
        .warnings(true)
        .extra_warnings(true)
        .compile("fmi_host_logger");
}
