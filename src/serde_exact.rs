//! Fixed-size arrays read exactly: serde (through `toml`) fills `[f64; 3]`
//! from the first three elements of a longer list and drops the rest
//! silently, so a 4-element `t_mm` or a 3x4 `K` loaded as valid. These
//! readers refuse any other length, saying what was expected.

use serde::de::Error;
use serde::{Deserialize, Deserializer};

fn exact<E: Error, T, const N: usize>(v: Vec<T>, what: &str) -> Result<[T; N], E> {
    let n = v.len();
    v.try_into()
        .map_err(|_| E::custom(format!("expected {N} {what}, found {n}")))
}

/// Exactly N values.
pub fn array<'de, D, T, const N: usize>(d: D) -> Result<[T; N], D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de>,
{
    exact(Vec::<T>::deserialize(d)?, "values")
}

/// Exactly N values, when present.
pub fn option_array<'de, D, T, const N: usize>(d: D) -> Result<Option<[T; N]>, D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de>,
{
    Option::<Vec<T>>::deserialize(d)?
        .map(|v| exact(v, "values"))
        .transpose()
}

/// A 3x3 matrix: three rows of three.
pub fn matrix3<'de, D: Deserializer<'de>>(d: D) -> Result<[[f64; 3]; 3], D::Error> {
    let rows = Vec::<Vec<f64>>::deserialize(d)?;
    let shape = format!(
        "{}x{}",
        rows.len(),
        rows.iter().map(Vec::len).max().unwrap_or(0)
    );
    if rows.len() != 3 || rows.iter().any(|r| r.len() != 3) {
        return Err(D::Error::custom(format!(
            "expected a 3x3 matrix (three rows of three), found {shape}"
        )));
    }
    let rows: Vec<[f64; 3]> = rows
        .into_iter()
        .map(|r| exact::<D::Error, f64, 3>(r, "values"))
        .collect::<Result<_, _>>()?;
    exact(rows, "rows")
}

/// OpenCV's five-coefficient distortion `[k1, k2, p1, p2, k3]`; the other
/// models OpenCV writes are named rather than truncated.
pub fn distortion5<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 5], D::Error> {
    let v = Vec::<f64>::deserialize(d)?;
    let model = match v.len() {
        8 => Some("OpenCV's rational model (k4-k6)"),
        12 => Some("OpenCV's thin-prism model (s1-s4)"),
        14 => Some("OpenCV's tilted model (tau_x, tau_y)"),
        _ => None,
    };
    if let Some(m) = model {
        return Err(D::Error::custom(format!(
            "{} coefficients are {m}; oresight takes the five [k1, k2, p1, p2, k3]: recalibrate with `oresight calibrate`, or OpenCV without that model",
            v.len()
        )));
    }
    exact(v, "coefficients [k1, k2, p1, p2, k3]")
}
