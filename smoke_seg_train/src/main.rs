fn main() {
    println!("smoke_seg_train {}: training is not built yet; see ARCHITECTURE.md.", env!("CARGO_PKG_VERSION"));
}
