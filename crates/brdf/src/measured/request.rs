//! What a request naming the measured model may say about it, checked alike on every route
//! that takes it (`/v1/evaluate`, `/v1/albedo`, `/v1/plot` layers): the interpolation among
//! its `params`, no `components`, and its material as the multipart `data` part.

use super::lookup::Interpolation;
use crate::params::ParamInput;
use crate::FieldError;
use std::collections::BTreeMap;

/// The model name that selects the uploaded material.
pub const MEASURED: &str = "measured";

/// The detail of a measured model without its material (pointer `/model`).
pub const NEEDS_MATERIAL: &str = "the measured model needs its material: send multipart/form-data with a `request` part (this JSON) and a `data` part (a MERL .binary)";

/// The detail of a `data` part on a request that names no measured model (pointer `/model`).
pub const DATA_WITHOUT_MEASURED: &str =
    "a `data` part was sent: it is the material of `\"model\": \"measured\"`";

/// The interpolation `params` ask for (nearest when they say nothing or are refused), with
/// every refusal in `errors` under `prefix` (`""` for a request, `/layers/2` for a layer).
pub fn measured_options(
    prefix: &str,
    params: &BTreeMap<String, ParamInput>,
    components_given: bool,
    errors: &mut Vec<FieldError>,
) -> Interpolation {
    let interpolation =
        match Interpolation::from_params(params.iter().map(|(k, v)| (k.as_str(), v))) {
            Ok(i) => i,
            Err(own) => {
                errors.extend(
                    own.into_iter()
                        .map(|e| FieldError::new(format!("{prefix}{}", e.pointer), e.detail)),
                );
                Interpolation::Nearest
            }
        };
    if components_given {
        errors.push(FieldError::new(
            format!("{prefix}/components"),
            "a measured material has no components; leave it out",
        ));
    }
    interpolation
}
