//! Special functions the models need to full double accuracy.
<<<<<<< HEAD

pub mod gamma;
=======
pub mod pow_f32;
>>>>>>> low
