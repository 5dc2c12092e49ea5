//! Ordering circle candidates into the board's grid.
//!
//! Both grid kinds are square lattices in the image: the symmetric grid
//! directly, the asymmetric one rotated by 45 degrees (its nearest neighbours
//! are diagonal). So one procedure serves both: grow a lattice from a seed
//! blob by stepping to the blob where each neighbour is predicted, updating
//! the step vectors as it goes (perspective shrinks them smoothly across the
//! board), then look for the board's pattern in the lattice under the
//! rotations of the square. A grown lattice that does not contain the whole
//! pattern is "not found", never a partial or guessed grid; a pattern that
//! fits in two places is refused as ambiguous.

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

/// Finds the board's grid among the blobs.
pub fn find_grid(blobs: &[Blob], board: &BoardSpec) -> Result<GridDetection, GridError> {
    let need = board.len();
    if blobs.len() < need {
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
    for &seed in order.iter().take(200) {
        if tried[seed] {
            continue;
        }
        for (u, v) in initial_steps(blobs, seed) {
            let lattice = grow(blobs, seed, u, v);
            largest = largest.max(lattice.len());
            if lattice.len() < need {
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

fn match_pattern(
    blobs: &[Blob],
    lattice: &HashMap<(i32, i32), usize>,
    board: &BoardSpec,
    cells: &[(i32, i32)],
) -> Result<Option<GridDetection>, GridError> {
    let mut found: Vec<(Vec<usize>, f64)> = Vec::new();
    for (m, shear) in ROTATIONS
        .iter()
        .flat_map(|m| SHEARS.iter().map(move |s| (m, s)))
    {
        let mapped: HashMap<(i32, i32), usize> = lattice
            .iter()
            .map(|(&k, &i)| (to_cell(board.kind, rotate(m, rotate(shear, k))), i))
            .collect();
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
            let a = affine(blobs, &ids, cells);
            found.push((ids, a[(0, 0)] + a[(1, 1)]));
        }
    }
    if found.is_empty() {
        return Ok(None);
    }
    let mut sets: Vec<Vec<usize>> = found
        .iter()
        .map(|(ids, _)| {
            let mut s = ids.clone();
            s.sort_unstable();
            s
        })
        .collect();
    sets.sort();
    sets.dedup();
    if sets.len() > 1 {
        return Err(GridError::Ambiguous(board.to_string()));
    }
    let (ids, _) = found
        .into_iter()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .expect("non-empty");
    let centres: Vec<Point2<f64>> = ids.iter().map(|&i| blobs[i].centre).collect();
    let lattice_pts: Vec<Point2<f64>> = cells
        .iter()
        .map(|&(x, y)| Point2::new(x as f64, y as f64))
        .collect();
    let h = homography(&lattice_pts, &centres).ok_or_else(|| {
        GridError::NotFound("the circles found are degenerate (collinear)".into())
    })?;
    // A true board maps onto its circles by one homography; a lattice that
    // wandered onto clutter does not.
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
    let mut radii: Vec<f64> = ids.iter().map(|&i| blobs[i].radius).collect();
    radii.sort_by(f64::total_cmp);
    Ok(Some(GridDetection {
        centres,
        radius_px: radii[radii.len() / 2],
        step_px: step,
        homography: h,
    }))
}

/// Least-squares linear part of the map from pattern cells to image points.
fn affine(blobs: &[Blob], ids: &[usize], cells: &[(i32, i32)]) -> Matrix2<f64> {
    let n = ids.len() as f64;
    let mc = cells.iter().fold(Vector2::zeros(), |a, &(x, y)| {
        a + Vector2::new(x as f64, y as f64)
    }) / n;
    let mp = ids
        .iter()
        .fold(Vector2::zeros(), |a, &i| a + blobs[i].centre.coords)
        / n;
    let (mut cc, mut pc) = (Matrix2::zeros(), Matrix2::zeros());
    for (&i, &(x, y)) in ids.iter().zip(cells) {
        let c = Vector2::new(x as f64, y as f64) - mc;
        let p = blobs[i].centre.coords - mp;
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

    #[test]
    fn missing_circle_or_no_board_is_not_found() {
        let board = BoardSpec::parse("circles:7x5:60").unwrap();
        let mut pts = view(&board, &tilted());
        pts.remove(17);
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
