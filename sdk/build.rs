// Rebuild the bindings when the WIT contract changes (the generate! macro reads it at compile
// time, which cargo does not track by itself).
fn main() {
    println!("cargo:rerun-if-changed=wit");
}
