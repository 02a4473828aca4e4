//! Prints the mean RGB of EXR files: `cargo run --example exr_mean -- a.exr b.exr`.
fn main() {
    for path in std::env::args().skip(1) {
        match neelab::output::read_exr(std::path::Path::new(&path)) {
            Ok(img) => println!("{path}: {}×{} mean {:?}", img.width, img.height, img.mean()),
            Err(e) => eprintln!("{e}"),
        }
    }
}
