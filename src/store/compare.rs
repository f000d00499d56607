//! Values of the tables one by one, compared by their bits: what `gearsweep verify` and
//! the refactoring check (`examples/compare_results.rs`) mean by "identical".

use arrow_array::cast::AsArray;
use arrow_array::types::{Float64Type, UInt32Type, UInt64Type};
use arrow_array::Array;
use arrow_schema::DataType;

/// One value of a table (one cell), as stored.
#[derive(Debug, Clone)]
pub enum Cell {
    /// a null
    Null,
    /// a Float64
    F64(f64),
    /// a UInt64
    U64(u64),
    /// a UInt32
    U32(u32),
    /// a Boolean
    Bool(bool),
    /// a Utf8 string
    Str(String),
    /// a List<Float64> (or of another supported type)
    List(Vec<Cell>),
    /// a type no table of the engine uses
    Unsupported(String),
}

impl Cell {
    /// Row `i` of `a`.
    pub fn at(a: &dyn Array, i: usize) -> Cell {
        if a.is_null(i) {
            return Cell::Null;
        }
        match a.data_type() {
            DataType::Float64 => Cell::F64(a.as_primitive::<Float64Type>().value(i)),
            DataType::UInt64 => Cell::U64(a.as_primitive::<UInt64Type>().value(i)),
            DataType::UInt32 => Cell::U32(a.as_primitive::<UInt32Type>().value(i)),
            DataType::Boolean => Cell::Bool(a.as_boolean().value(i)),
            DataType::Utf8 => Cell::Str(a.as_string::<i32>().value(i).to_string()),
            DataType::List(_) => {
                let v = a.as_list::<i32>().value(i);
                Cell::List((0..v.len()).map(|j| Cell::at(v.as_ref(), j)).collect())
            }
            t => Cell::Unsupported(t.to_string()),
        }
    }

    /// Whether the two are the same bits (floats by their bit pattern, so NaN equals
    /// the same NaN and 0.0 differs from −0.0).
    pub fn same_bits(&self, other: &Cell) -> bool {
        match (self, other) {
            (Cell::Null, Cell::Null) => true,
            (Cell::F64(a), Cell::F64(b)) => a.to_bits() == b.to_bits(),
            (Cell::U64(a), Cell::U64(b)) => a == b,
            (Cell::U32(a), Cell::U32(b)) => a == b,
            (Cell::Bool(a), Cell::Bool(b)) => a == b,
            (Cell::Str(a), Cell::Str(b)) => a == b,
            (Cell::List(a), Cell::List(b)) => a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.same_bits(y)),
            _ => false,
        }
    }

    /// The relative difference of two floats (or the largest over two lists of floats of
    /// one length): |a − b| / max(|a|, |b|), 0 for the same bits or two NaNs, infinite
    /// for a NaN against a number or a null against a value. `None` for values that are
    /// not floats, which must match exactly.
    pub fn rel_diff(&self, other: &Cell) -> Option<f64> {
        let rel = |a: f64, b: f64| {
            if a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()) {
                0.0
            } else if a.is_nan() || b.is_nan() || a.is_infinite() || b.is_infinite() {
                f64::INFINITY
            } else {
                (a - b).abs() / a.abs().max(b.abs())
            }
        };
        match (self, other) {
            (Cell::F64(a), Cell::F64(b)) => Some(rel(*a, *b)),
            (Cell::F64(_), Cell::Null) | (Cell::Null, Cell::F64(_)) => Some(f64::INFINITY),
            (Cell::List(a), Cell::List(b)) if a.iter().chain(b).all(|c| matches!(c, Cell::F64(_) | Cell::Null)) => {
                if a.len() != b.len() {
                    return Some(f64::INFINITY);
                }
                Some(a.iter().zip(b).map(|(x, y)| x.rel_diff(y).unwrap_or(f64::INFINITY)).fold(0.0, f64::max))
            }
            _ => None,
        }
    }
}

impl std::fmt::Display for Cell {
    /// Floats with all their digits (the shortest text that reads back to the same bits).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Cell::Null => write!(f, "null"),
            Cell::F64(x) => write!(f, "{x:?}"),
            Cell::U64(x) => write!(f, "{x}"),
            Cell::U32(x) => write!(f, "{x}"),
            Cell::Bool(x) => write!(f, "{x}"),
            Cell::Str(s) => write!(f, "{s:?}"),
            Cell::List(v) => {
                write!(f, "[")?;
                for (i, c) in v.iter().enumerate() {
                    if i > 0 {
                        write!(f, ", ")?;
                    }
                    write!(f, "{c}")?;
                }
                write!(f, "]")
            }
            Cell::Unsupported(t) => write!(f, "(a value of type {t})"),
        }
    }
}

/// The first row at which two columns of one length differ in their bits.
pub fn first_difference(a: &dyn Array, b: &dyn Array) -> Option<usize> {
    (0..a.len().min(b.len())).find(|&i| !Cell::at(a, i).same_bits(&Cell::at(b, i)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bits_not_values() {
        assert!(Cell::F64(f64::NAN).same_bits(&Cell::F64(f64::NAN)));
        assert!(!Cell::F64(0.0).same_bits(&Cell::F64(-0.0)));
        assert!(!Cell::F64(1.0).same_bits(&Cell::F64(1.0 + f64::EPSILON)));
        assert!(!Cell::F64(1.0).same_bits(&Cell::Null));
        assert_eq!(Cell::F64(1.0).rel_diff(&Cell::F64(1.0 + f64::EPSILON)), Some(f64::EPSILON / (1.0 + f64::EPSILON)));
        assert_eq!(Cell::F64(1.0).rel_diff(&Cell::F64(f64::NAN)), Some(f64::INFINITY));
        assert_eq!(Cell::Str("ok".into()).rel_diff(&Cell::Str("ok".into())), None);
        let l = |v: &[f64]| Cell::List(v.iter().map(|&x| Cell::F64(x)).collect());
        assert_eq!(l(&[1.0, 2.0]).rel_diff(&l(&[1.0, 2.5])), Some(0.2));
        assert_eq!(l(&[1.0]).rel_diff(&l(&[1.0, 2.0])), Some(f64::INFINITY));
    }
}
