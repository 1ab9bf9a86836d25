//! A plain, literal Alg. 2 (queue of reachable grid states, node by node, every state of every
//! step expanded again) on the same lattice and transition model, for the tests.

use std::collections::HashMap;

use super::grid::Lattice;
use super::solver::{Path, PathNode};
use super::transition::TransitionModel;

/// A grid state `(v node, theta node, omega node)`.
type State = (usize, usize, i64);

/// Alg. 2: from rest, find the first step at which `(target_v, 0, 0)` is reachable.
/// Returns the path (backtracked through the recorded predecessors) or `None` if not
/// reached within `max_steps`.
pub fn literal_alg2(lat: &Lattice, model: &TransitionModel, target_v: usize, max_steps: usize) -> Option<Path> {
    let mm = lat.m_max as i64;
    let start: State = (lat.v_zero, 0, 0);
    // State(x) <- predecessor, per step (the trajectory record of Alg. 2).
    let mut record: Vec<HashMap<State, (State, i64)>> = Vec::new();
    let mut queue: Vec<State> = vec![start];
    for _t in 0..max_steps {
        let mut next: HashMap<State, (State, i64)> = HashMap::new();
        let mut next_queue = Vec::new();
        for &xc in &queue {
            let (v, j, m) = xc;
            for dm in -mm..=mm {
                let Some((j2, m2)) = lat.successor(j, m, dm) else { continue };
                // "if x meets the stability constraint": the transition's admissible shifts.
                let sh = model.shift(lat, j, m, dm);
                for s in sh.lo..=sh.hi {
                    let v2 = v as i64 + s as i64;
                    if v2 < 0 || v2 > lat.v_nodes as i64 {
                        continue;
                    }
                    let x: State = (v2 as usize, j2, m2);
                    if next.contains_key(&x) {
                        continue;
                    }
                    next.insert(x, (xc, dm));
                    next_queue.push(x);
                    if x == (target_v, 0, 0) {
                        record.push(next);
                        return Some(trace(&record, x));
                    }
                }
            }
        }
        if next_queue.is_empty() {
            return None;
        }
        record.push(next);
        queue = next_queue;
    }
    None
}

fn trace(record: &[HashMap<State, (State, i64)>], end: State) -> Path {
    let mut nodes = vec![PathNode { v: end.0, j: end.1, m: end.2 }];
    let mut controls = Vec::new();
    let mut x = end;
    for layer in record.iter().rev() {
        let (prev, dm) = layer[&x];
        nodes.push(PathNode { v: prev.0, j: prev.1, m: prev.2 });
        controls.push(dm);
        x = prev;
    }
    nodes.reverse();
    controls.reverse();
    Path { nodes, controls }
}
