//! Measured materials: the MERL `.binary` file ([`merl_file`]), its lookup at any directions
//! ([`lookup`]), its albedo ([`albedo`]), and measured data for fitting ([`data`]).

pub mod albedo;
pub mod data;
pub mod lookup;
pub mod merl_file;
pub mod request;
pub mod weights;

pub use albedo::{Integrate, MeasuredAlbedo};
pub use data::{MeasuredData, Measurement};
pub use lookup::Interpolation;
pub use merl_file::{read_merl, write_merl, MeasuredMaterial, MerlError};
pub use request::{measured_options, DATA_WITHOUT_MEASURED, MEASURED, NEEDS_MATERIAL};
