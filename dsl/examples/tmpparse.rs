fn main() {
    let text = std::fs::read_to_string("/tmp/dump/rc100000.eham").unwrap();
    let mut best = f64::MAX;
    for _ in 0..4 {
        let t = std::time::Instant::now();
        let f = ehac_dsl::parse_file(ehac_dsl::FileId(0), &text).unwrap();
        best = best.min(t.elapsed().as_secs_f64());
        drop(f);
    }
    println!("parse best of 4: {best:.3} s");
}
