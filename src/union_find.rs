//! The one union-find (disjoint sets over dense ids `0..n`), for every place
//! that groups pixels, cells, regions or blobs. A union keeps the smaller
//! of the two roots, so a set's root is its smallest id: callers number
//! their sets in id order (raster order) from that, and a parent is never
//! larger than its child. `find` halves the path on the way up.

/// Disjoint sets of the ids `0..len()`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct UnionFind {
    parent: Vec<u32>,
}

impl UnionFind {
    /// `n` singletons.
    pub fn new(n: usize) -> Self {
        UnionFind {
            parent: (0..n as u32).collect(),
        }
    }

    /// A forest given as each id's parent (a root's own id), e.g. strips'
    /// forests put end to end with their ids offset.
    pub fn from_parents(parent: Vec<u32>) -> Self {
        debug_assert!(parent.iter().all(|&p| (p as usize) < parent.len()));
        UnionFind { parent }
    }

    /// Adds a singleton; its id.
    pub fn push(&mut self) -> u32 {
        let id = self.parent.len() as u32;
        self.parent.push(id);
        id
    }

    /// How many ids there are.
    pub fn len(&self) -> usize {
        self.parent.len()
    }

    /// Whether there are no ids at all.
    pub fn is_empty(&self) -> bool {
        self.parent.is_empty()
    }

    /// The root of `i`'s set.
    pub fn find(&mut self, mut i: u32) -> u32 {
        while self.parent[i as usize] != i {
            let up = self.parent[self.parent[i as usize] as usize];
            self.parent[i as usize] = up;
            i = up;
        }
        i
    }

    /// Joins the sets of `a` and `b`: the joined set's root, the smaller of
    /// their two roots.
    pub fn union(&mut self, a: u32, b: u32) -> u32 {
        let (ra, rb) = (self.find(a), self.find(b));
        let r = ra.min(rb);
        self.parent[ra.max(rb) as usize] = r;
        r
    }

    /// `union`, telling whether the two were apart before.
    pub fn join(&mut self, a: u32, b: u32) -> bool {
        let (ra, rb) = (self.find(a), self.find(b));
        self.union(ra, rb);
        ra != rb
    }

    /// Puts the set whose root is `child` under the root `into`, whichever id
    /// is smaller: for a merge that decides its survivor by something else
    /// (a watershed's higher top). Sets joined so no longer have their
    /// smallest id as root.
    pub fn attach(&mut self, child: u32, into: u32) {
        debug_assert!(self.parent[child as usize] == child && self.parent[into as usize] == into);
        self.parent[child as usize] = into;
    }

    /// Each id's set number, 1, 2, ... in the order of the sets' smallest
    /// ids (raster order where ids are), and how many sets there are. Needs
    /// every root to be its set's smallest id (no `attach`).
    pub fn number_sets(&mut self) -> (Vec<u32>, u32) {
        let mut number = vec![0u32; self.len()];
        let mut next = 0;
        for i in 0..self.len() {
            let r = self.find(i as u32) as usize;
            debug_assert!(r <= i, "a root is its set's smallest id");
            number[i] = if r == i {
                next += 1;
                next
            } else {
                number[r]
            };
        }
        (number, next)
    }

    /// Each id's parent as it stands (roots are their own).
    pub fn parents(&self) -> &[u32] {
        &self.parent
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unions_keep_the_smallest_id_as_root() {
        let mut uf = UnionFind::new(6);
        assert_eq!(uf.union(4, 2), 2);
        assert_eq!(uf.union(5, 4), 2);
        assert_eq!(uf.union(3, 1), 1);
        assert_eq!(uf.find(5), 2);
        assert_eq!(uf.union(5, 3), 1);
        assert!(!uf.join(2, 4), "already one set");
        assert!(uf.join(0, 5));
        let roots: Vec<u32> = (0..6).map(|i| uf.find(i)).collect();
        assert_eq!(roots, vec![0, 0, 0, 0, 0, 0]);
        assert!(uf
            .parents()
            .iter()
            .enumerate()
            .all(|(i, &p)| p as usize <= i));
        let mut two = UnionFind::new(5);
        two.union(4, 1);
        two.union(3, 4);
        assert_eq!(two.number_sets(), (vec![1, 2, 3, 2, 2], 3));
        assert_eq!(uf.push(), 6);
        assert_eq!(uf.find(6), 6);
        assert_eq!(uf.len(), 7);
    }

    #[test]
    fn attach_keeps_the_chosen_root() {
        let mut uf = UnionFind::new(4);
        uf.attach(0, 3);
        uf.attach(1, 3);
        assert_eq!((uf.find(0), uf.find(1), uf.find(2)), (3, 3, 2));
        let forest = UnionFind::from_parents(vec![0, 0, 1, 3]);
        let mut f = forest.clone();
        assert_eq!((f.find(2), f.find(3)), (0, 3));
    }
}
