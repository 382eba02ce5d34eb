//! Same scenario, seed and commands: bit-identical trajectories.

use celltwin::scenario::Scenario;
use celltwin::port::{ArmIo, CellIo, GantryTarget, Station};
use celltwin::world::{VisualPose, World};

fn run(trial: u64) -> Vec<Vec<VisualPose>> {
    let mut s = Scenario::default_embedded().unwrap();
    s.spec.ur5.enabled = true;
    let mut w = World::for_trial(&s, trial).unwrap();
    for i in 0..3 {
        w.add_pallet(-0.2 - 0.2 * i as f64, Some(0)).unwrap();
    }
    let mut port = w.port();
    port.move_gantry(GantryTarget { x_m: 0.9, y_m: 0.3, z_m: 0.1, r_rad: 1.0 }).unwrap();
    port.move_arm([0.3, -1.0, 0.8, -0.5, 1.0, 0.2], 0.0).unwrap();
    let mut out = Vec::new();
    for k in 0..6 {
        w.run_for(0.5);
        if k == 3 {
            w.port().set_clamp(Station::Loading, true);
        }
        out.push(w.visual_poses());
    }
    out
}

#[test]
fn the_same_seed_gives_bit_identical_trajectories_and_another_trial_differs() {
    let (a, b, c) = (run(4), run(4), run(5));
    assert_eq!(a, b);
    assert_ne!(a, c);
}
