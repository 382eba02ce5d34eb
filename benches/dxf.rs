//! Reading a DXF drawing as a frame model: each fixture of a kind (bulged polylines, splines,
//! nested blocks, binary, a title block filtered by layer), from bytes in memory.

use std::path::Path;

use celltwin::scenario::dxf::{DxfOptions, parse_bytes};
use criterion::{Criterion, criterion_group, criterion_main};

fn bench(c: &mut Criterion) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/dxf");
    for (name, layers) in [("lwpolyline", vec![]), ("spline", vec![]), ("insert", vec![]), ("binary-r2018", vec![]), ("titleblock", vec!["PART".to_string()])] {
        let path = dir.join(format!("{name}.dxf"));
        let bytes = std::fs::read(&path).unwrap();
        let options = DxfOptions { layers, ..DxfOptions::default() };
        c.bench_function(&format!("dxf/{name}"), |b| b.iter(|| parse_bytes(&path, &bytes, &options).unwrap()));
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
