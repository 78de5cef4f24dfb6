//! Errors of the core: bad input or bad parameters (never a panic for either).

use std::fmt;

#[derive(Debug, Clone, PartialEq)]
pub enum CoreError {
    /// Input data that cannot be used (shape, sizes, non-finite where finite values are required).
    Input(String),
    /// A parameter outside its bounds or an unknown name.
    Param(String),
}

impl fmt::Display for CoreError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CoreError::Input(m) => write!(f, "{m}"),
            CoreError::Param(m) => write!(f, "{m}"),
        }
    }
}

impl std::error::Error for CoreError {}

pub type Result<T> = std::result::Result<T, CoreError>;
