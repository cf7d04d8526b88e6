//! Links the host build of the firmware as a defmt target: defmt's symbol table through a
//! host copy of its linker script (defmt-host.x), and a non-PIE executable so that the log
//! frames' indices are the symbols' addresses in the ELF that decodes them.
fn main() {
    let dir = std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets it");
    println!("cargo::rerun-if-changed=defmt-host.x");
    println!("cargo::rustc-link-arg-bin=s3m-ecu-host=-T{dir}/defmt-host.x");
    println!("cargo::rustc-link-arg-bin=s3m-ecu-host=-no-pie");
}
