//! Ordering circle candidates into the board's grid.
//!
//! Both grid kinds are square lattices in the image: the symmetric grid
//! directly, the asymmetric one rotated by 45 degrees (its nearest neighbours
//! are diagonal). So one procedure serves both: grow a lattice from a seed
//! blob by stepping to the blob where each neighbour is predicted, updating
//! the step vectors as it goes (perspective shrinks them smoothly across the
//! board), then look for the board's pattern in the lattice under the
//! rotations of the square. A pattern that fits in two places is refused
//! as ambiguous. A lattice that lacks a few of the board's circles (at most
//! an eighth, each between found circles along a row, column or diagonal:
//! a far board's pixel-wide circle that fell across four pixels) is
//! completed from the homography of the found ones, and the completed
//! centres are named so the caller can refine them in the image; a gap is
//! never extrapolated past the found circles, so a board cut by the image
//! edge or a shadow stays "not found".

use super::blobs::Blob;
use super::board::{BoardSpec, GridKind};
use super::homography::{homography, Homography};
use nalgebra::{Matrix2, Point2, Vector2};
use std::collections::{HashMap, VecDeque};

#[derive(Clone, Debug, thiserror::Error, PartialEq)]
pub enum GridError {
    #[error("board not found: {0}")]
    NotFound(String),
    #[error("board ambiguous: the {0} pattern fits more than one set of circles")]
    Ambiguous(String),
}

/// The board's circles in the image, in the board's order.
#[derive(Clone, Debug)]
pub struct GridDetection {
    pub centres: Vec<Point2<f64>>,
    /// Median circle radius, pixels.
    pub radius_px: f64,
    /// Median distance between lattice neighbours, pixels.
    pub step_px: f64,
    /// Board lattice (units of the spacing) to image.
    pub homography: Homography,
    /// Indices into `centres` predicted by `homography` where the lattice
    /// had no blob (empty for a board found whole).
    pub completed: Vec<usize>,
}

/// The 2x2 integer rotations of the square (no mirrors: the board is seen
/// from its printed face, so its handedness in the image is fixed).
const ROTATIONS: [[i32; 4]; 4] = [[1, 0, 0, 1], [0, -1, 1, 0], [-1, 0, 0, -1], [0, 1, -1, 0]];

/// Unimodular shears of the lattice coordinates. A board tilted steeply
/// enough that its rows and columns meet at under 41 degrees in the image
/// is grown on a diagonal basis (the seed's steps must be near right
/// angles), so its circles are the same points under coordinates one shear
/// away from the board's.
const SHEARS: [[i32; 4]; 5] = [
    [1, 0, 0, 1],
    [1, 1, 0, 1],
    [1, -1, 0, 1],
    [1, 0, 1, 1],
    [1, 0, -1, 1],
];

fn rotate(m: &[i32; 4], (a, b): (i32, i32)) -> (i32, i32) {
    (m[0] * a + m[1] * b, m[2] * a + m[3] * b)
}

/// Lattice coordinates (square lattice steps) to pattern cells.
fn to_cell(kind: GridKind, (a, b): (i32, i32)) -> (i32, i32) {
    match kind {
        GridKind::Circles => (a, b),
        GridKind::Acircles => (a + b, b - a),
    }
}

/// Index permutations that map the board's pattern onto itself by a
/// rotation: for each, `perm[k]` is the circle that takes circle k's place.
/// A 7x5 symmetric grid has two (identity and half turn); an asymmetric grid
/// with an odd number of rows has only the identity.
pub fn symmetries(board: &BoardSpec) -> Vec<Vec<usize>> {
    let cells = board.cells();
    let index: HashMap<(i32, i32), usize> =
        cells.iter().enumerate().map(|(i, &c)| (c, i)).collect();
    let mut out = Vec::new();
    for m in ROTATIONS {
        let rotated: Vec<(i32, i32)> = cells.iter().map(|&c| rotate(&m, c)).collect();
        let lo = |pts: &[(i32, i32)]| {
            pts.iter()
                .fold((i32::MAX, i32::MAX), |a, c| (a.0.min(c.0), a.1.min(c.1)))
        };
        let (min, omin) = (lo(&rotated), lo(&cells));
        // Translated so the rotated pattern's bounding box is the original's.
        let perm: Option<Vec<usize>> = rotated
            .iter()
            .map(|c| {
                index
                    .get(&(c.0 - min.0 + omin.0, c.1 - min.1 + omin.1))
                    .copied()
            })
            .collect();
        if let Some(p) = perm {
            out.push(p);
        }
    }
    out
}

struct Node {
    blob: usize,
    /// Local lattice steps along +a and +b.
    u: Vector2<f64>,
    v: Vector2<f64>,
}

/// Grows a lattice from `seed` with initial steps `u`, `v`.
fn grow(
    blobs: &[Blob],
    seed: usize,
    u: Vector2<f64>,
    v: Vector2<f64>,
) -> HashMap<(i32, i32), usize> {
    let mut nodes: HashMap<(i32, i32), Node> = HashMap::new();
    let mut used = vec![false; blobs.len()];
    used[seed] = true;
    nodes.insert((0, 0), Node { blob: seed, u, v });
    let mut queue = VecDeque::from([(0, 0)]);
    let r0 = blobs[seed].radius;
    // Two passes: the second retries, from the lattice grown so far, the
    // places the first could not predict well (a steep corner of the board).
    for pass in 0..2 {
        if pass == 1 {
            queue.extend(nodes.keys().copied());
        }
        while let Some((a, b)) = queue.pop_front() {
            let (p, nu, nv, rp) = {
                let n = &nodes[&(a, b)];
                (blobs[n.blob].centre, n.u, n.v, blobs[n.blob].radius)
            };
            for (da, db) in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
                let key = (a + da, b + db);
                if nodes.contains_key(&key) {
                    continue;
                }
                // Extrapolate from the node behind when there is one: it follows
                // the perspective change of the step better than the inherited
                // one. Else complete a parallelogram with a side neighbour that
                // already has its own step in this direction.
                let at = |k: (i32, i32)| nodes.get(&k).map(|n| blobs[n.blob].centre);
                let side = [(db, da), (-db, -da)].into_iter().find_map(|(ea, eb)| {
                    Some(at((a + ea + da, b + eb + db))? - at((a + ea, b + eb))?)
                });
                let step = match (nodes.get(&(a - da, b - db)), side) {
                    (Some(back), _) => p - blobs[back.blob].centre,
                    (None, Some(s)) => s,
                    (None, None) => nu * da as f64 + nv * db as f64,
                };
                let target = p + step;
                let tol = 0.3 * step.norm();
                let best = blobs
                    .iter()
                    .enumerate()
                    .filter(|(i, bl)| {
                        // Neighbouring circles are nearly the same size even on
                        // a steeply tilted board; clutter and noise rarely are.
                        !used[*i]
                            && (bl.centre - target).norm() < tol
                            && bl.radius < 1.4 * rp + 0.6
                            && bl.radius > rp / 1.4 - 0.6
                            && bl.radius < 2.5 * r0 + 1.0
                            && bl.radius > r0 / 2.5 - 1.0
                    })
                    .min_by(|x, y| {
                        (x.1.centre - target)
                            .norm()
                            .total_cmp(&(y.1.centre - target).norm())
                    });
                if let Some((i, bl)) = best {
                    used[i] = true;
                    let actual = bl.centre - p;
                    let (u2, v2) = if da != 0 {
                        (actual * da as f64, nv)
                    } else {
                        (nu, actual * db as f64)
                    };
                    nodes.insert(
                        key,
                        Node {
                            blob: i,
                            u: u2,
                            v: v2,
                        },
                    );
                    queue.push_back(key);
                }
            }
        }
    }
    nodes.into_iter().map(|(k, n)| (k, n.blob)).collect()
}

/// Finds the board's grid among the blobs, whole.
pub fn find_grid(blobs: &[Blob], board: &BoardSpec) -> Result<GridDetection, GridError> {
    search(blobs, board, false)
}

/// Finds the board's grid among the blobs, whole or, failing that, with a
/// few inner circles completed (`GridDetection::completed`).
pub fn find_grid_completing(blobs: &[Blob], board: &BoardSpec) -> Result<GridDetection, GridError> {
    search(blobs, board, true)
}

fn search(blobs: &[Blob], board: &BoardSpec, complete: bool) -> Result<GridDetection, GridError> {
    let need = board.len();
    let may_lack = if complete { max_missing(need) } else { 0 };
    if blobs.len() + may_lack < need {
        return Err(GridError::NotFound(format!(
            "{} circle-like blobs in the image, the {} board has {need}",
            blobs.len(),
            board
        )));
    }
    let cells = board.cells();
    let mut tried = vec![false; blobs.len()];
    let mut largest = 0usize;
    // Seeds in order of how many thresholds they survived (a printed
    // circle survives most of the sweep; a far board's 1 px specks of floor
    // texture outnumber its circles and survive a few), then of how typical
    // their size is: clutter is rarely the size of most circles.
    let mut radii: Vec<f64> = blobs.iter().map(|b| b.radius).collect();
    radii.sort_by(f64::total_cmp);
    let typical = radii[radii.len() / 2];
    let mut order: Vec<usize> = (0..blobs.len()).collect();
    order.sort_by(|&a, &b| {
        blobs[b].repeats.cmp(&blobs[a].repeats).then(
            (blobs[a].radius - typical)
                .abs()
                .total_cmp(&(blobs[b].radius - typical).abs()),
        )
    });
    let mut partial: Vec<HashMap<(i32, i32), usize>> = Vec::new();
    for &seed in order.iter().take(200) {
        if tried[seed] {
            continue;
        }
        for (u, v) in initial_steps(blobs, seed) {
            let lattice = grow(blobs, seed, u, v);
            largest = largest.max(lattice.len());
            if lattice.len() < need {
                if complete
                    && lattice.len() + may_lack >= need
                    && !partial.iter().any(|p| same_blobs(p, &lattice))
                {
                    partial.push(lattice);
                }
                continue;
            }
            if let Some(d) = match_pattern(blobs, &lattice, board, &cells)? {
                return Ok(d);
            }
            // A lattice much larger than the board is clutter-ridden: its
            // blobs need not seed again. (A board-sized one may have grown
            // on a sheared basis, so its blobs stay seeds.)
            if lattice.len() > 2 * need {
                for &i in lattice.values() {
                    tried[i] = true;
                }
            }
        }
    }
    // No lattice holds the whole board: one that lacks only a few inner
    // circles of it is the board, if it is so in one way only.
    let mut completions = partial
        .iter()
        .filter_map(|l| complete_pattern(blobs, l, board, &cells).transpose());
    if let Some(first) = completions.next() {
        let d = first?;
        let same = |o: &GridDetection| {
            o.centres
                .iter()
                .zip(&d.centres)
                .all(|(a, b)| (a - b).norm() < 0.5)
        };
        if completions.all(|o| o.map(|o| same(&o)).unwrap_or(false)) {
            return Ok(d);
        }
        return Err(GridError::Ambiguous(board.to_string()));
    }
    // A lattice larger than the board in which the board's shape was not
    // found is clutter (a floor pattern, a second board): "98 of the 35
    // circles" said the opposite of what happened.
    let found = if largest > need {
        format!("the regular lattices among them (up to {largest} blobs) are larger than the {board} board's {need} circles, and none has the board's shape")
    } else {
        format!("the largest regular lattice among them has {largest} of the {need} circles of the {board} board")
    };
    Err(GridError::NotFound(format!(
        "{} circle-like blobs; {found}",
        blobs.len()
    )))
}

/// Candidate lattice steps at a seed: pairs of near neighbours roughly at
/// right angles, the shortest first, the longer at most 2.5 times the
/// shorter (a board tilted about its diagonal brings one diagonal
/// neighbour to under half the distance of the other). More than one,
/// because in a tilted asymmetric grid a row neighbour (two spacings away)
/// can look as near, and as square, as the true diagonal one.
fn initial_steps(blobs: &[Blob], seed: usize) -> Vec<(Vector2<f64>, Vector2<f64>)> {
    let p = blobs[seed].centre;
    let mut near: Vec<(f64, Vector2<f64>)> = blobs
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != seed)
        .map(|(_, b)| {
            let d = b.centre - p;
            (d.norm(), d)
        })
        .collect();
    near.sort_by(|a, b| a.0.total_cmp(&b.0));
    near.truncate(8);
    let mut out = Vec::new();
    for (a, &(lu, u)) in near.iter().enumerate().take(2) {
        if lu < 2.0 * blobs[seed].radius {
            continue;
        }
        for &(l, d) in near.iter().skip(a + 1) {
            let cos = u.dot(&d) / (lu * l);
            if cos.abs() < 0.75 && l < 2.5 * lu && out.len() < 8 {
                // Right-handed in the image (y down): v is u turned clockwise on screen.
                let v = if u.x * d.y - u.y * d.x > 0.0 { d } else { -d };
                out.push((u, v));
            }
        }
    }
    out
}

/// The lattice's blobs keyed by board cell, under each rotation of the
/// square and each shear: every way the lattice can lie on the board.
fn in_board_cells(
    lattice: &HashMap<(i32, i32), usize>,
    kind: GridKind,
) -> impl Iterator<Item = HashMap<(i32, i32), usize>> + '_ {
    ROTATIONS
        .iter()
        .flat_map(|m| SHEARS.iter().map(move |s| (m, s)))
        .map(move |(m, shear)| {
            lattice
                .iter()
                .map(|(&k, &i)| (to_cell(kind, rotate(m, rotate(shear, k))), i))
                .collect()
        })
}

/// Whether the placements found use one set of blobs (a symmetric board's
/// orderings do); two sets are two boards' worth of circles: ambiguous.
fn one_set_of_circles(placements: impl Iterator<Item = Vec<usize>>) -> bool {
    let mut sets: Vec<Vec<usize>> = placements
        .map(|mut s| {
            s.sort_unstable();
            s
        })
        .collect();
    sets.sort();
    sets.dedup();
    sets.len() <= 1
}

fn match_pattern(
    blobs: &[Blob],
    lattice: &HashMap<(i32, i32), usize>,
    board: &BoardSpec,
    cells: &[(i32, i32)],
) -> Result<Option<GridDetection>, GridError> {
    let mut found: Vec<(Vec<usize>, f64)> = Vec::new();
    for mapped in in_board_cells(lattice, board.kind) {
        for &origin in mapped.keys() {
            let o = (origin.0 - cells[0].0, origin.1 - cells[0].1);
            let ids: Option<Vec<usize>> = cells
                .iter()
                .map(|c| mapped.get(&(c.0 + o.0, c.1 + o.1)).copied())
                .collect();
            let Some(ids) = ids else { continue };
            // How close the board's +x direction is to the image's +x: the
            // convention that picks one of a symmetric grid's orderings, the
            // same way in the RGB and the ToF image of one view.
            let pts: Vec<Point2<f64>> = ids.iter().map(|&i| blobs[i].centre).collect();
            let a = affine(&pts, cells);
            found.push((ids, a[(0, 0)] + a[(1, 1)]));
        }
    }
    if found.is_empty() {
        return Ok(None);
    }
    if !one_set_of_circles(found.iter().map(|(ids, _)| ids.clone())) {
        return Err(GridError::Ambiguous(board.to_string()));
    }
    let (ids, _) = found
        .into_iter()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .expect("non-empty");
    let centres: Vec<Point2<f64>> = ids.iter().map(|&i| blobs[i].centre).collect();
    let radii: Vec<f64> = ids.iter().map(|&i| blobs[i].radius).collect();
    fitted(cells, centres, radii, Vec::new())
}

/// The detection of `centres` (board order) if one homography of the
/// board's lattice carries them: a true board maps onto its circles by one
/// homography; a lattice that wandered onto clutter does not. `radii`: the
/// blobs' radii, `completed`: the centres the blobs did not give.
fn fitted(
    cells: &[(i32, i32)],
    centres: Vec<Point2<f64>>,
    mut radii: Vec<f64>,
    completed: Vec<usize>,
) -> Result<Option<GridDetection>, GridError> {
    let lattice_pts: Vec<Point2<f64>> = cells
        .iter()
        .map(|&(x, y)| Point2::new(x as f64, y as f64))
        .collect();
    let h = homography(&lattice_pts, &centres).ok_or_else(|| {
        GridError::NotFound("the circles found are degenerate (collinear)".into())
    })?;
    let step = {
        let mut s: Vec<f64> = cells
            .iter()
            .map(|&(x, y)| {
                (h.apply(&Point2::new(x as f64 + 1.0, y as f64))
                    - h.apply(&Point2::new(x as f64, y as f64)))
                .norm()
            })
            .collect();
        s.sort_by(f64::total_cmp);
        s[s.len() / 2]
    };
    let worst = lattice_pts
        .iter()
        .zip(&centres)
        .map(|(l, c)| (h.apply(l) - c).norm())
        .fold(0.0, f64::max);
    // Loose enough for the barrel distortion of a wide lens near the image
    // edge; a lattice grown over clutter misses by a large part of a step.
    if worst > 0.3 * step + 0.5 {
        return Ok(None);
    }
    radii.sort_by(f64::total_cmp);
    Ok(Some(GridDetection {
        centres,
        radius_px: radii[radii.len() / 2],
        step_px: step,
        homography: h,
        completed,
    }))
}

/// How many of a board's `need` circles a lattice may lack and still be
/// completed: an eighth (4 of 35, 5 of 44).
fn max_missing(need: usize) -> usize {
    need / 8
}

fn same_blobs(a: &HashMap<(i32, i32), usize>, b: &HashMap<(i32, i32), usize>) -> bool {
    a.len() == b.len() && {
        let mut x: Vec<usize> = a.values().copied().collect();
        let mut y: Vec<usize> = b.values().copied().collect();
        x.sort_unstable();
        y.sort_unstable();
        x == y
    }
}

/// The board in a lattice that lacks a few of its circles: every
/// placement of the pattern (rotation, shear, origin) whose absent cells
/// number at most `max_missing` and each lie between found circles along
/// a line of the board; `None` when there is none or when two placements disagree.
/// The absent centres are the found ones' homography there.
fn complete_pattern(
    blobs: &[Blob],
    lattice: &HashMap<(i32, i32), usize>,
    board: &BoardSpec,
    cells: &[(i32, i32)],
) -> Result<Option<GridDetection>, GridError> {
    let on_board: std::collections::HashSet<(i32, i32)> = cells.iter().copied().collect();
    let mut placements: Vec<Vec<Option<usize>>> = Vec::new();
    for mapped in in_board_cells(lattice, board.kind) {
        let mut origins: Vec<(i32, i32)> = mapped
            .keys()
            .flat_map(|k| cells.iter().map(move |c| (k.0 - c.0, k.1 - c.1)))
            .collect();
        origins.sort_unstable();
        origins.dedup();
        for o in origins {
            let at = |c: &(i32, i32)| mapped.get(&(c.0 + o.0, c.1 + o.1)).copied();
            let ids: Vec<Option<usize>> = cells.iter().map(at).collect();
            let absent = ids.iter().filter(|i| i.is_none()).count();
            if absent == 0 || absent > max_missing(cells.len()) {
                continue;
            }
            // Interpolated, never extrapolated: each absent cell has found
            // circles on both sides of it along one line of the board.
            let found_along = |c: &(i32, i32), d: (i32, i32)| {
                let mut p = (c.0 + d.0, c.1 + d.1);
                while on_board.contains(&p) {
                    if at(&p).is_some() {
                        return true;
                    }
                    p = (p.0 + d.0, p.1 + d.1);
                }
                false
            };
            let between = cells
                .iter()
                .zip(&ids)
                .filter(|(_, i)| i.is_none())
                .all(|(c, _)| {
                    board_steps(board.kind)
                        .iter()
                        .any(|&(dx, dy)| found_along(c, (dx, dy)) && found_along(c, (-dx, -dy)))
                });
            if between {
                placements.push(ids);
            }
        }
    }
    let Some(ids) = placements.first() else {
        return Ok(None);
    };
    // One board, seen the same way: the same circles in the same cells. A
    // symmetric board's half-turn is another placement of the same
    // circles; the image convention picks one, as for a whole board.
    if !one_set_of_circles(
        placements
            .iter()
            .map(|p| p.iter().flatten().copied().collect()),
    ) {
        return Err(GridError::Ambiguous(board.to_string()));
    }
    let (lat, img): (Vec<Point2<f64>>, Vec<Point2<f64>>) = cells
        .iter()
        .zip(ids)
        .filter_map(|(&(x, y), i)| Some((Point2::new(x as f64, y as f64), blobs[(*i)?].centre)))
        .unzip();
    let Some(h) = homography(&lat, &img) else {
        return Ok(None);
    };
    // Of a symmetric board's orderings, the one whose +x points most along
    // the image's, as for a whole board.
    let mut best: Option<(f64, GridDetection)> = None;
    for p in &placements {
        let centres: Vec<Point2<f64>> = cells
            .iter()
            .zip(p)
            .map(|(&(x, y), i)| match i {
                Some(i) => blobs[*i].centre,
                None => h.apply(&Point2::new(x as f64, y as f64)),
            })
            .collect();
        let a = affine(&centres, cells);
        let score = a[(0, 0)] + a[(1, 1)];
        let radii: Vec<f64> = p.iter().flatten().map(|&i| blobs[i].radius).collect();
        let completed: Vec<usize> = (0..p.len()).filter(|&k| p[k].is_none()).collect();
        if let Some(d) = fitted(cells, centres, radii, completed)? {
            if best.as_ref().is_none_or(|b| score > b.0) {
                best = Some((score, d));
            }
        }
    }
    Ok(best.map(|b| b.1))
}

/// The steps to a circle's neighbours on either side along the board's
/// lines (rows, columns, diagonals), in the cell coordinates of
/// `BoardSpec::cells`.
fn board_steps(kind: GridKind) -> [(i32, i32); 4] {
    match kind {
        GridKind::Circles => [(1, 0), (0, 1), (1, 1), (1, -1)],
        // An asymmetric board's rows step two cells across; its nearest
        // neighbours are the diagonal ones.
        GridKind::Acircles => [(2, 0), (0, 2), (1, 1), (1, -1)],
    }
}

/// Least-squares linear part of the map from pattern cells to image points.
fn affine(points: &[Point2<f64>], cells: &[(i32, i32)]) -> Matrix2<f64> {
    let n = points.len() as f64;
    let mc = cells.iter().fold(Vector2::zeros(), |a, &(x, y)| {
        a + Vector2::new(x as f64, y as f64)
    }) / n;
    let mp = points.iter().fold(Vector2::zeros(), |a, p| a + p.coords) / n;
    let (mut cc, mut pc) = (Matrix2::zeros(), Matrix2::zeros());
    for (q, &(x, y)) in points.iter().zip(cells) {
        let c = Vector2::new(x as f64, y as f64) - mc;
        let p = q.coords - mp;
        cc += c * c.transpose();
        pc += p * c.transpose();
    }
    pc * cc.try_inverse().unwrap_or_else(Matrix2::identity)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::board::BoardSpec;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn blobs_from(pts: &[Point2<f64>], r: f64) -> Vec<Blob> {
        pts.iter()
            .map(|&c| Blob {
                centre: c,
                radius: r,
                repeats: 5,
            })
            .collect()
    }

    /// The board's circles through a projective map, plus clutter.
    fn view(board: &BoardSpec, h: &Homography) -> Vec<Point2<f64>> {
        board
            .cells()
            .iter()
            .map(|&(x, y)| h.apply(&Point2::new(x as f64, y as f64)))
            .collect()
    }

    fn tilted() -> Homography {
        Homography::from_matrix(nalgebra::Matrix3::new(
            38.0, -9.0, 300.0, 7.0, 35.0, 200.0, 0.0004, 0.0009, 1.0,
        ))
    }

    #[test]
    fn a_far_board_among_many_floor_specks_is_seeded_by_its_circles() {
        // A far ToF view: the board's 35 circles, 1.4 px in radius and
        // steady over 18 of the sweep's thresholds, among 300 specks of
        // floor texture 1 px in radius that survive 4, some of them beside
        // the board on its lattice. With the specks seeding first, a
        // speck's lattice reached the board and made it ambiguous; in a
        // simulated view like it (calibration recording C, another noise
        // draw, view 5, ToF lens blur on) the board was not found.
        let board = BoardSpec::parse("circles:7x5:60").unwrap();
        let h = Homography::from_matrix(nalgebra::Matrix3::new(
            5.7, 0.6, 500.0, 0.1, 5.7, 110.0, 0.0, 0.0, 1.0,
        ));
        let speck = |centre| Blob {
            centre,
            radius: 1.0,
            repeats: 4,
        };
        // The specks first: the order the sweep found them in does not
        // decide which blobs seed the lattice.
        let mut blobs = Vec::new();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for _ in 0..300 {
            let c = Point2::new(rng.gen_range(0.0..640.0), rng.gen_range(0.0..480.0));
            if (c - h.apply(&Point2::new(3.0, 2.0))).norm() > 40.0 {
                blobs.push(speck(c));
            }
        }
        blobs.extend(view(&board, &h).into_iter().map(|centre| Blob {
            centre,
            radius: 1.4,
            repeats: 18,
        }));
        // Two on the board's bottom row line beyond its right edge.
        blobs.push(speck(h.apply(&Point2::new(7.0, 4.0))));
        blobs.push(speck(h.apply(&Point2::new(8.0, 4.0))));
        let d = find_grid(&blobs, &board).expect("the board");
        assert_eq!(d.centres.len(), 35);
        for c in &d.centres {
            assert!(
                blobs.iter().any(|b| b.repeats == 18 && b.centre == *c),
                "{c:?} is a speck"
            );
        }
    }

    #[test]
    fn a_steeply_tilted_board_is_found_on_a_sheared_basis() {
        // Rows and columns meet at 35 degrees in the image, so no pair of
        // neighbours is near a right angle but a diagonal one; an extra
        // blob on the lattice beyond the board makes it 36 points.
        let board = BoardSpec::parse("circles:7x5:60").unwrap();
        let (a, b) = (35f64.to_radians(), 14.0);
        let h = Homography::from_matrix(nalgebra::Matrix3::new(
            b,
            b * a.cos(),
            400.0,
            0.0,
            b * a.sin(),
            300.0,
            0.0,
            0.0,
            1.0,
        ));
        let mut pts = view(&board, &h);
        pts.push(h.apply(&Point2::new(7.0, 0.0)));
        let d = find_grid(&blobs_from(&pts, 2.5), &board).expect("the board");
        assert_eq!(d.centres.len(), 35);
        for (c, want) in d.centres.iter().zip(view(&board, &h)) {
            assert!(
                (c - want).norm() < 1e-6 || d.centres.contains(&want),
                "{c:?}"
            );
        }
        assert!(
            !d.centres.contains(&pts[35]),
            "the extra blob is not a circle"
        );
    }

    #[test]
    fn a_lattice_larger_than_the_board_is_not_called_part_of_it() {
        // A 14x7 field of blobs (a floor pattern) and a 4x11 asymmetric board.
        let pts: Vec<Point2<f64>> = (0..7)
            .flat_map(|i| {
                (0..14).map(move |j| Point2::new(100.0 + 30.0 * j as f64, 100.0 + 30.0 * i as f64))
            })
            .collect();
        let board = BoardSpec::parse("acircles:4x11:40").unwrap();
        match find_grid(&blobs_from(&pts, 6.0), &board) {
            Err(GridError::NotFound(msg)) => {
                // Before: "the largest regular lattice among them has 98 of the 44 circles".
                assert!(!msg.contains("98 of the 44"), "{msg}");
                assert!(
                    msg.contains("up to 98 blobs")
                        && msg.contains("larger than")
                        && msg.contains("44 circles"),
                    "{msg}"
                );
            }
            other => panic!("a square field is no asymmetric board: {other:?}"),
        }
    }

    #[test]
    fn orders_both_kinds_under_perspective_and_clutter() {
        for spec in ["circles:7x5:60", "acircles:4x11:40"] {
            let board = BoardSpec::parse(spec).unwrap();
            let truth = view(&board, &tilted());
            let mut pts = truth.clone();
            // Clutter: stray blobs around, one close to the board.
            pts.extend([
                Point2::new(100.0, 80.0),
                Point2::new(620.0, 90.0),
                Point2::new(250.0, 600.0),
            ]);
            pts.reverse();
            let d = find_grid(&blobs_from(&pts, 6.0), &board).unwrap();
            for (k, (a, b)) in d.centres.iter().zip(&truth).enumerate() {
                assert!(
                    (a - b).norm() < 1e-9,
                    "{spec}: circle {k} at {a:?}, expected {b:?}"
                );
            }
        }
    }

    #[test]
    fn half_turned_symmetric_board_keeps_the_image_convention() {
        let board = BoardSpec::parse("circles:7x5:60").unwrap();
        assert_eq!(symmetries(&board).len(), 2);
        assert_eq!(
            symmetries(&BoardSpec::parse("acircles:4x11:40").unwrap()).len(),
            1
        );
        // The same board rotated by 180 degrees in the image: the order is
        // still the one whose first circle is at the top left.
        let h = tilted();
        let turned = Homography::from_matrix(
            h.matrix() * nalgebra::Matrix3::new(-1.0, 0.0, 6.0, 0.0, -1.0, 4.0, 0.0, 0.0, 1.0),
        );
        let pts = view(&board, &turned);
        let d = find_grid(&blobs_from(&pts, 6.0), &board).unwrap();
        let perm = &symmetries(&board)[1];
        for k in 0..board.len() {
            assert!((d.centres[k] - pts[perm[k]]).norm() < 1e-9);
        }
    }

    /// A few inner circles without a blob (a far board's pixel-wide
    /// circles) are completed from the others, and named; a corner or too
    /// many are not, and the board stays not found.
    #[test]
    fn a_board_lacking_a_few_inner_circles_is_completed_and_no_more() {
        for spec in ["circles:7x5:60", "acircles:4x11:40"] {
            let board = BoardSpec::parse(spec).unwrap();
            let truth = view(&board, &tilted());
            let lacking = [9, 17, 22];
            let pts: Vec<Point2<f64>> = (0..truth.len())
                .filter(|i| !lacking.contains(i))
                .map(|i| truth[i])
                .collect();
            let blobs = blobs_from(&pts, 6.0);
            assert!(find_grid(&blobs, &board).is_err(), "{spec}: found whole");
            let d = find_grid_completing(&blobs, &board).unwrap();
            assert_eq!(d.completed, lacking, "{spec}");
            for (c, t) in d.centres.iter().zip(&truth) {
                assert!((c - t).norm() < 1e-6, "{spec}: {c} against {t}");
            }
            let cut = |gone: &[usize]| -> Vec<Point2<f64>> {
                (0..truth.len())
                    .filter(|i| !gone.contains(i))
                    .map(|i| truth[i])
                    .collect()
            };
            // A corner has neighbours on one side only; six inner circles
            // are more than an eighth of either board.
            for gone in [&[0usize][..], &[8, 9, 10, 17, 22, 23]] {
                let e = find_grid_completing(&blobs_from(&cut(gone), 6.0), &board).unwrap_err();
                assert!(
                    matches!(e, GridError::NotFound(_)),
                    "{spec} without {gone:?}: {e}"
                );
            }
        }
    }

    #[test]
    fn missing_corner_or_no_board_is_not_found() {
        let board = BoardSpec::parse("circles:7x5:60").unwrap();
        let mut pts = view(&board, &tilted());
        pts.remove(0);
        let e = find_grid(&blobs_from(&pts, 6.0), &board).unwrap_err();
        assert!(matches!(e, GridError::NotFound(_)), "{e}");
        // A 6x6 lattice cannot hold a 7x5 board; an 8x5 one holds it twice.
        let square = BoardSpec::parse("circles:6x6:60").unwrap();
        let pts = view(&square, &tilted());
        assert!(find_grid(&blobs_from(&pts, 6.0), &board).is_err());
        let wide = BoardSpec::parse("circles:8x5:60").unwrap();
        let pts = view(&wide, &tilted());
        let e = find_grid(&blobs_from(&pts, 6.0), &board).unwrap_err();
        assert!(matches!(e, GridError::Ambiguous(_)), "{e}");
        // Random scatter.
        let scatter: Vec<Point2<f64>> = (0..60)
            .map(|i| Point2::new((i * 37 % 101) as f64 * 6.0, (i * 53 % 89) as f64 * 7.0))
            .collect();
        assert!(find_grid(&blobs_from(&scatter, 4.0), &board).is_err());
    }

    #[test]
    fn an_asymmetric_board_foreshortened_along_a_diagonal_is_found() {
        // Tilted about one of its diagonals: the circles along the other
        // diagonal come 0.45 times as close, so a circle's nearest
        // neighbours are 2.2 times nearer one way than the other.
        let board = BoardSpec::parse("acircles:4x11:40").unwrap();
        let n = nalgebra::Vector2::new(1.0, 1.0).normalize();
        let m = (nalgebra::Matrix2::identity() - n * n.transpose() * 0.55) * 20.0;
        let h = Homography::from_matrix(nalgebra::Matrix3::new(
            m[(0, 0)],
            m[(0, 1)],
            300.0,
            m[(1, 0)],
            m[(1, 1)],
            200.0,
            0.0,
            0.0,
            1.0,
        ));
        let pts = view(&board, &h);
        let d = find_grid(&blobs_from(&pts, 3.0), &board).expect("the board");
        assert_eq!(d.centres.len(), 44);
        assert!(d.centres.iter().all(|c| pts.contains(c)));
    }
}
