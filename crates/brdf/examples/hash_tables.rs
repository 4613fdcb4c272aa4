//! Prints an FNV-1a hash of the f32 values of a few fixed-node LUT requests, for checking that
//! two versions of the core produce byte-identical tables (run it from both and compare; done
//! for issue 13 against 6d835c6: all equal). `cargo run --release -p brdf --example hash_tables`.

use brdf::lut::LutRequest;
use std::sync::atomic::AtomicBool;
const REQS: &[&str] = &[
    r#"{"kind":"dfg","model":"cook_torrance","params":{"distribution":"ggx","geometry":"smith"},"roughness":{"mapping":"perceptual"},"size":[16,16],"accuracy":{"nodes":32}}"#,
    r#"{"kind":"dfg","model":"cook_torrance","diffuse":true,"params":{"kd":0.3},"size":[8,8],"accuracy":{"nodes":16}}"#,
    r#"{"kind":"albedo","model":"bagher_sgd","size":[8,8],"accuracy":{"nodes":32}}"#,
    r#"{"kind":"dfg","model":"low_microfacet","diffuse":true,"roughness":{"mapping":"direct"},"size":[8,8],"accuracy":{"nodes":16}}"#,
    r#"{"kind":"dfg","model":"guo_retro","diffuse":true,"layout":"filament_multiscatter","size":[8,8],"accuracy":{"nodes":24,"azimuthal_nodes":12}}"#,
    r#"{"kind":"albedo_average","model":"guo_retro","size":[6],"mu_nodes":8,"accuracy":{"nodes":16}}"#,
    r#"{"kind":"dfg","model":"bagher_sgd","params":{"shadowing":"smith"},"texel":"node","size":[5,4],"accuracy":{"nodes":16}}"#,
];
fn main() {
    for r in REQS {
        let req: LutRequest = serde_json::from_str(r).expect("parses");
        let t = req
            .validate()
            .expect("valid")
            .run(&AtomicBool::new(false))
            .expect("runs");
        let mut h: u64 = 0xcbf29ce484222325;
        for v in &t.values {
            for b in v.to_bits().to_le_bytes() {
                h ^= b as u64;
                h = h.wrapping_mul(0x100000001b3);
            }
        }
        println!("{:016x} {} values", h, t.values.len());
    }
}
