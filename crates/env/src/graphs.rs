//! Room graphs of the global env: the six connected four-room graphs of the paper's Figure 4.

/// The six connected, undirected four-room graphs up to isomorphism (the paper's Figure 4), as
/// edge lists: path, star, cycle, paw (triangle and a pendant), diamond (K4 less an edge), K4.
pub const FOUR_ROOM_GRAPHS: [&[(usize, usize)]; 6] = [
    &[(0, 1), (1, 2), (2, 3)],
    &[(0, 1), (0, 2), (0, 3)],
    &[(0, 1), (1, 2), (2, 3), (0, 3)],
    &[(0, 1), (1, 2), (0, 2), (2, 3)],
    &[(0, 1), (0, 2), (1, 2), (1, 3), (2, 3)],
    &[(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)],
];

/// The adjacency matrix of graph `k` of [`FOUR_ROOM_GRAPHS`] (`None` past 5).
pub fn four_room_adjacency(k: usize) -> Option<Vec<Vec<bool>>> {
    let edges = FOUR_ROOM_GRAPHS.get(k)?;
    let mut adj = vec![vec![false; 4]; 4];
    for &(a, b) in edges.iter() {
        adj[a][b] = true;
        adj[b][a] = true;
    }
    Some(adj)
}

/// Entries of the upper triangle of an n x n matrix (without the diagonal): n (n - 1) / 2.
pub fn upper_triangle_len(n: usize) -> usize {
    n * n.saturating_sub(1) / 2
}

/// Hop counts between rooms by breadth-first search (`INFINITY` where unreachable).
pub(crate) fn hop_distances(adj: &[Vec<bool>]) -> Vec<Vec<f64>> {
    let n = adj.len();
    (0..n)
        .map(|s| {
            let mut d = vec![f64::INFINITY; n];
            d[s] = 0.0;
            let mut queue = std::collections::VecDeque::from([s]);
            while let Some(u) = queue.pop_front() {
                for v in 0..n {
                    if adj[u].get(v).copied().unwrap_or(false) && d[v].is_infinite() {
                        d[v] = d[u] + 1.0;
                        queue.push_back(v);
                    }
                }
            }
            d
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeSet;

    fn connected(mask: u32, edges: &[(usize, usize)]) -> bool {
        let mut adj = vec![vec![false; 4]; 4];
        for (k, &(a, b)) in edges.iter().enumerate() {
            if mask & (1 << k) != 0 {
                adj[a][b] = true;
                adj[b][a] = true;
            }
        }
        hop_distances(&adj)[0].iter().all(|d| d.is_finite())
    }

    /// The smallest edge mask over the 24 relabellings.
    fn canonical(mask: u32, edges: &[(usize, usize)]) -> u32 {
        let mut best = u32::MAX;
        let mut perm = [0usize, 1, 2, 3];
        let mut perms = Vec::new();
        permute(&mut perm, 0, &mut perms);
        for p in perms {
            let mut m = 0;
            for (k, &(a, b)) in edges.iter().enumerate() {
                if mask & (1 << k) != 0 {
                    let (x, y) = (p[a].min(p[b]), p[a].max(p[b]));
                    let idx = edges.iter().position(|&e| e == (x, y)).unwrap();
                    m |= 1 << idx;
                }
            }
            best = best.min(m);
        }
        best
    }

    fn permute(p: &mut [usize; 4], k: usize, out: &mut Vec<[usize; 4]>) {
        if k == 4 {
            out.push(*p);
            return;
        }
        for i in k..4 {
            p.swap(k, i);
            permute(p, k + 1, out);
            p.swap(k, i);
        }
    }

    #[test]
    fn the_six_graphs_are_the_connected_ones_up_to_isomorphism() {
        let edges = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)];
        let all: BTreeSet<u32> = (0..64u32)
            .filter(|&m| connected(m, &edges))
            .map(|m| canonical(m, &edges))
            .collect();
        assert_eq!(all.len(), 6);
        let ours: BTreeSet<u32> = FOUR_ROOM_GRAPHS
            .iter()
            .map(|g| {
                let m = g
                    .iter()
                    .map(|&(a, b)| {
                        1u32 << edges
                            .iter()
                            .position(|&e| e == (a.min(b), a.max(b)))
                            .unwrap()
                    })
                    .sum();
                canonical(m, &edges)
            })
            .collect();
        assert_eq!(ours, all);
        // Edge counts 3, 3, 4, 4, 5, 6.
        let counts: Vec<usize> = FOUR_ROOM_GRAPHS.iter().map(|g| g.len()).collect();
        assert_eq!(counts, vec![3, 3, 4, 4, 5, 6]);
    }

    #[test]
    fn hops_on_the_path_graph() {
        let adj = four_room_adjacency(0).unwrap();
        let d = hop_distances(&adj);
        assert_eq!(d[0], vec![0.0, 1.0, 2.0, 3.0]);
        assert!(four_room_adjacency(6).is_none());
    }
}
