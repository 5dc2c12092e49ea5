//! Row-major grids of pixels or cells: the neighbourhood walks every grid
//! of the crate uses (a cell's neighbours that lie inside the grid).

/// The 8 neighbours of cell `c` inside a `cw` x `ch` row-major grid, in
/// raster order.
pub fn neighbours8(c: usize, cw: usize, ch: usize) -> impl Iterator<Item = usize> {
    const RASTER: [(isize, isize); 8] = [
        (-1, -1),
        (0, -1),
        (1, -1),
        (-1, 0),
        (1, 0),
        (-1, 1),
        (0, 1),
        (1, 1),
    ];
    inside(c, cw, ch, RASTER)
}

/// The 8 neighbours of cell `c`, the four sharing an edge with it first
/// (left, right, above, below), then the diagonals: for a search that
/// takes the first, nearest match.
pub fn nearest8(c: usize, cw: usize, ch: usize) -> impl Iterator<Item = usize> {
    const NEAREST: [(isize, isize); 8] = [
        (-1, 0),
        (1, 0),
        (0, -1),
        (0, 1),
        (-1, -1),
        (1, -1),
        (-1, 1),
        (1, 1),
    ];
    inside(c, cw, ch, NEAREST)
}

/// The cells at `offsets` from `c` that lie inside the grid, in that order.
fn inside(
    c: usize,
    cw: usize,
    ch: usize,
    offsets: [(isize, isize); 8],
) -> impl Iterator<Item = usize> {
    let (x, y) = ((c % cw) as isize, (c / cw) as isize);
    offsets
        .into_iter()
        .map(move |(dx, dy)| (x + dx, y + dy))
        .filter(move |&(xx, yy)| xx >= 0 && yy >= 0 && (xx as usize) < cw && (yy as usize) < ch)
        .map(move |(xx, yy)| yy as usize * cw + xx as usize)
}

/// The 4 neighbours of cell `c` inside a `cw` x `ch` row-major grid.
pub fn neighbours4(c: usize, cw: usize, ch: usize) -> impl Iterator<Item = usize> {
    let (x, y) = (c % cw, c / cw);
    [
        (x > 0).then(|| c - 1),
        (x + 1 < cw).then(|| c + 1),
        (y > 0).then(|| c - cw),
        (y + 1 < ch).then(|| c + cw),
    ]
    .into_iter()
    .flatten()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn neighbours_stay_inside_the_grid_in_raster_order() {
        // 3 x 2: cell 1 is on the top edge, cell 3 in the bottom-left corner.
        assert_eq!(
            neighbours8(1, 3, 2).collect::<Vec<_>>(),
            vec![0, 2, 3, 4, 5]
        );
        assert_eq!(neighbours8(3, 3, 2).collect::<Vec<_>>(), vec![0, 1, 4]);
        assert_eq!(neighbours4(4, 3, 2).collect::<Vec<_>>(), vec![3, 5, 1]);
        assert_eq!(nearest8(4, 3, 2).collect::<Vec<_>>(), vec![3, 5, 1, 0, 2]);
    }
}
