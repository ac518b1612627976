fn main() {
    let path = std::env::args().nth(1).unwrap();
    let model = ehac::Model::compile_file(
        std::path::Path::new(&path),
        &ehac::CompileOptions {
            interpreter: true,
            ..Default::default()
        },
    )
    .unwrap();
    let c = model.compiled();
    let n = ehac_jit::NativeTape::compile(&c.residual).unwrap();
    println!("ops {} loops {}", c.residual.ops.len(), n.loops());
}
