//! The calibration board as the solver sees it: which grid, how far apart
//! the circles are, which way the contrast goes, and where every circle
//! centre lies on the board (OpenCV's object-point convention, so boards and
//! figures carry over from OpenCV's tools).

use nalgebra::Point2;
use std::fmt;

/// Symmetric (`circles`) or asymmetric (`acircles`) circle grid.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GridKind {
    Circles,
    Acircles,
}

/// A circle-grid board: `cols` circles per row, `rows` rows.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoardSpec {
    pub kind: GridKind,
    pub cols: u32,
    pub rows: u32,
    /// Centre-to-centre spacing in metres (for `acircles`, OpenCV's: half the
    /// distance between two circles of one row).
    pub spacing_m: f64,
    pub dark_on_light: bool,
}

#[derive(Debug, thiserror::Error, PartialEq)]
#[error("board `{text}`: {msg} (expected KIND:COLSxROWS[:SPACING_MM], e.g. acircles:4x11:20 or circles:7x5:60)")]
pub struct BoardParseError {
    pub text: String,
    pub msg: String,
}

/// The most circles on one side of a board (printed boards have tens).
pub const MAX_SIDE: u32 = 64;

impl BoardSpec {
    /// Parses `KIND:COLSxROWS[:SPACING_MM]`; the spacing defaults to 1 mm,
    /// which leaves intrinsics unchanged (they do not depend on it). Whether
    /// the text gave a spacing: `has_spacing`.
    pub fn parse(text: &str) -> Result<BoardSpec, BoardParseError> {
        let err = |msg: &str| BoardParseError {
            text: text.to_string(),
            msg: msg.to_string(),
        };
        let mut parts = text.split(':');
        let kind = match parts.next().unwrap_or("") {
            "circles" => GridKind::Circles,
            "acircles" => GridKind::Acircles,
            _ => return Err(err("the kind must be `circles` or `acircles`")),
        };
        let size = parts
            .next()
            .ok_or_else(|| err("the grid size is missing"))?;
        let (c, r) = size
            .split_once(['x', 'X'])
            .ok_or_else(|| err("the grid size must be COLSxROWS"))?;
        let cols: u32 = c.parse().map_err(|_| err("COLS must be a whole number"))?;
        let rows: u32 = r.parse().map_err(|_| err("ROWS must be a whole number"))?;
        let spacing_mm: f64 = match parts.next() {
            Some(s) => s.parse().map_err(|_| err("SPACING_MM must be a number"))?,
            None => 1.0,
        };
        if parts.next().is_some() {
            return Err(err("too many `:` fields"));
        }
        BoardSpec::new(kind, cols, rows, spacing_mm / 1000.0, true).map_err(|m| err(&m))
    }

    /// Whether a `KIND:COLSxROWS[:SPACING_MM]` text gives the spacing: a
    /// cross-calibration's translation scales with it, so without one the
    /// recording's is taken (or the board refused), never 1 mm.
    pub fn has_spacing(text: &str) -> bool {
        text.split(':').count() >= 3
    }

    /// Builds a spec from a calibration recording's `[board]` section.
    pub fn from_meta(
        kind: &str,
        cols: u32,
        rows: u32,
        spacing_mm: f64,
        dark_on_light: bool,
    ) -> Result<BoardSpec, String> {
        let kind = match kind {
            "circles" => GridKind::Circles,
            "acircles" => GridKind::Acircles,
            k => return Err(format!("board.kind `{k}` must be `circles` or `acircles`")),
        };
        BoardSpec::new(kind, cols, rows, spacing_mm / 1000.0, dark_on_light)
    }

    fn new(
        kind: GridKind,
        cols: u32,
        rows: u32,
        spacing_m: f64,
        dark_on_light: bool,
    ) -> Result<BoardSpec, String> {
        // First the bound: 100000x100000 overflowed u32 and then took 24 GB.
        if cols > MAX_SIDE || rows > MAX_SIDE {
            return Err(format!(
                "a {cols}x{rows} grid is too large: at most {MAX_SIDE} circles a side"
            ));
        }
        if cols < 2 || rows < 2 || cols * rows < 6 {
            return Err(format!(
                "a {cols}x{rows} grid is too small: at least 2x3 circles are needed"
            ));
        }
        if !(spacing_m.is_finite() && spacing_m > 0.0) {
            return Err("the spacing must be a positive number of millimetres".into());
        }
        Ok(BoardSpec {
            kind,
            cols,
            rows,
            spacing_m,
            dark_on_light,
        })
    }

    pub fn len(&self) -> usize {
        (self.cols * self.rows) as usize
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Integer lattice position of circle `(row i, col j)` in units of the
    /// spacing: `(j, i)`, or `(2j + i mod 2, i)` for an asymmetric grid.
    pub fn cell(&self, i: u32, j: u32) -> (i32, i32) {
        match self.kind {
            GridKind::Circles => (j as i32, i as i32),
            GridKind::Acircles => ((2 * j + i % 2) as i32, i as i32),
        }
    }

    /// Every circle's lattice cell, in OpenCV's order (row by row).
    pub fn cells(&self) -> Vec<(i32, i32)> {
        (0..self.rows)
            .flat_map(|i| (0..self.cols).map(move |j| (i, j)))
            .map(|(i, j)| self.cell(i, j))
            .collect()
    }

    /// Circle centres on the board plane (z = 0), metres, OpenCV's order.
    pub fn object_points(&self) -> Vec<Point2<f64>> {
        self.cells()
            .into_iter()
            .map(|(x, y)| Point2::new(x as f64 * self.spacing_m, y as f64 * self.spacing_m))
            .collect()
    }
}

impl fmt::Display for BoardSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let kind = match self.kind {
            GridKind::Circles => "circles",
            GridKind::Acircles => "acircles",
        };
        write!(
            f,
            "{kind}:{}x{}:{}",
            self.cols,
            self.rows,
            self.spacing_m * 1000.0
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_names_what_is_wrong() {
        let b = BoardSpec::parse("acircles:4x11:20").unwrap();
        assert_eq!((b.kind, b.cols, b.rows), (GridKind::Acircles, 4, 11));
        assert!((b.spacing_m - 0.02).abs() < 1e-12);
        assert_eq!(b.to_string(), "acircles:4x11:20");
        assert_eq!(BoardSpec::parse("circles:7x5").unwrap().spacing_m, 0.001);
        assert!(!BoardSpec::has_spacing("circles:7x5") && BoardSpec::has_spacing("circles:7x5:60"));
        let big = BoardSpec::parse("circles:100000x100000:60").unwrap_err();
        assert!(big.msg.contains("too large"), "{}", big.msg);
        assert!(BoardSpec::parse("circles:65x5:60")
            .unwrap_err()
            .msg
            .contains("at most 64"));
        for bad in [
            "squares:4x11",
            "acircles:4by11",
            "acircles:4x11:-3",
            "circles:1x9",
            "circles",
        ] {
            let e = BoardSpec::parse(bad).unwrap_err().to_string();
            assert!(e.contains(bad) && e.contains("KIND:COLSxROWS"), "{e}");
        }
    }

    #[test]
    fn object_points_follow_opencv() {
        let b = BoardSpec::parse("acircles:4x11:40").unwrap();
        let p = b.object_points();
        assert_eq!(p.len(), 44);
        // Second row is shifted by one spacing, OpenCV's (2j + i mod 2) * s.
        assert!((p[4] - Point2::new(0.04, 0.04)).norm() < 1e-12);
        assert!((p[3] - Point2::new(0.24, 0.0)).norm() < 1e-12);
        let s = BoardSpec::parse("circles:7x5:60").unwrap().object_points();
        assert!((s[8] - Point2::new(0.06, 0.06)).norm() < 1e-12);
    }
}
