//! The banded order of a system's variables: reverse Cuthill-McKee on their coupling graph,
//! so that a chain's Jacobian is banded and [`super::TallQr::factorise`] costs `O(m^2 b)`.

/// An order of the nodes of a graph (`neighbours[i]`: the nodes coupled to `i`, either way)
/// that keeps coupled nodes close (reverse Cuthill-McKee): each component from a node of least
/// degree, breadth first, neighbours by increasing degree, the whole reversed. A chain's
/// variables, ordered so, give a banded Jacobian for [`super::TallQr::factorise`].
pub fn banded_order(neighbours: &[Vec<usize>]) -> Vec<usize> {
    let n = neighbours.len();
    let degree = |i: usize| neighbours[i].len();
    let mut seen = vec![false; n];
    let mut order = Vec::with_capacity(n);
    let mut by_degree: Vec<usize> = (0..n).collect();
    by_degree.sort_by_key(|&i| (degree(i), i));
    for &root in &by_degree {
        if seen[root] {
            continue;
        }
        seen[root] = true;
        let start = order.len();
        order.push(root);
        let mut head = start;
        while head < order.len() {
            let node = order[head];
            head += 1;
            let mut next: Vec<usize> = neighbours[node].iter().copied().filter(|&j| !seen[j]).collect();
            next.sort_by_key(|&j| (degree(j), j));
            next.dedup();
            for j in next {
                seen[j] = true;
                order.push(j);
            }
        }
    }
    order.reverse();
    order
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_banded_order_of_a_shuffled_chain_is_a_chain() {
        // A path 0 - 1 - ... - 19 with its labels shuffled: the order must walk it end to end.
        let n = 20;
        let label: Vec<usize> = (0..n).map(|i| (i * 7) % n).collect();
        let mut neighbours = vec![Vec::new(); n];
        for i in 0..n - 1 {
            neighbours[label[i]].push(label[i + 1]);
            neighbours[label[i + 1]].push(label[i]);
        }
        let order = banded_order(&neighbours);
        let mut sorted = order.clone();
        sorted.sort();
        assert_eq!(sorted, (0..n).collect::<Vec<_>>());
        let place: Vec<usize> = {
            let mut p = vec![0; n];
            for (pos, &node) in order.iter().enumerate() {
                p[node] = pos;
            }
            p
        };
        for i in 0..n - 1 {
            assert_eq!(place[label[i]].abs_diff(place[label[i + 1]]), 1, "{order:?}");
        }
    }
}
