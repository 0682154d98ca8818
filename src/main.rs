fn main() {
    println!("spinup-tutor");
}
