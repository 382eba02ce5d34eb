//! The same scenario and seed give byte-identical PNGs on one backend: run to run, from a fresh
//! renderer, and from threads sharing one renderer.

use std::io::Cursor;

use celltwin::render::{Antialiasing, CellMeshes, Renderer, cell_views};
use celltwin::scenario::Scenario;

fn png_views(scenario: &Scenario, renderer: &Renderer, meshes: &CellMeshes, seed: u64) -> Vec<(String, Vec<u8>)> {
    cell_views(scenario, renderer, meshes, seed)
        .unwrap()
        .into_iter()
        .map(|(name, frame)| {
            let mut png = Vec::new();
            frame.image.write_to(&mut Cursor::new(&mut png), image::ImageFormat::Png).unwrap();
            (name, png)
        })
        .collect()
}

#[test]
fn same_seed_gives_identical_pngs_run_to_run_and_across_threads() {
    let scenario = Scenario::default_embedded().unwrap();
    let aa = Antialiasing::from_settings(&scenario.spec.render);
    let renderer = Renderer::new(aa).expect("a graphics adapter (GPU, llvmpipe or lavapipe)");
    let meshes = CellMeshes::upload(&renderer, &scenario).unwrap();
    let first = png_views(&scenario, &renderer, &meshes, 7);
    assert_eq!(first.iter().map(|(n, _)| n.as_str()).collect::<Vec<_>>(), ["offline", "online"]);
    assert_eq!(first, png_views(&scenario, &renderer, &meshes, 7), "run to run");
    assert_ne!(first, png_views(&scenario, &renderer, &meshes, 8), "another seed, other noise");

    let fresh = Renderer::new(aa).unwrap();
    let fresh_meshes = CellMeshes::upload(&fresh, &scenario).unwrap();
    assert_eq!(first, png_views(&scenario, &fresh, &fresh_meshes, 7), "fresh renderer");

    std::thread::scope(|s| {
        let threads: Vec<_> = (0..2).map(|_| s.spawn(|| png_views(&scenario, &renderer, &meshes, 7))).collect();
        for t in threads {
            assert_eq!(first, t.join().unwrap(), "across threads");
        }
    });
}

#[test]
fn renderer_is_send_and_sync() {
    fn shareable<T: Send + Sync>() {}
    shareable::<Renderer>();
}
