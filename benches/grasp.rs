//! Grasp planning time per plan for each shipped frame model, in both search modes.

use celltwin::grasp::{SearchMode, SearchParams, plan_grasp};
use criterion::{Criterion, criterion_group, criterion_main};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[path = "../tests/grasp_common/mod.rs"]
mod grasp_common;
use grasp_common::{Pose, measure, shipped, square};

fn bench(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let sq = square();
    for model in shipped() {
        let input = measure(&model, Pose::random(&mut rng), false);
        for mode in [SearchMode::Paper, SearchMode::MaxClearance] {
            let params = SearchParams::new(mode, &sq);
            c.bench_function(&format!("grasp/{}/{mode:?}", model.name), |b| b.iter(|| plan_grasp(&input, &sq, &params).unwrap()));
        }
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
