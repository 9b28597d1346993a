//! Device limits are checked before any allocation and reported with the numbers involved.

use crate::common;
use volcast::backend::wgpu::WgpuBackend;
use volcast::backend::Backend;
use volcast::Error;

#[test]
fn volume_over_the_3d_texture_limit_is_refused_with_both_sizes() {
    let mut b = WgpuBackend::new().expect("wgpu adapter");
    let max = b.context().limits.max_texture_dimension_3d;
    let sc = common::scene(common::uniform_u8([max + 1, 1, 2], 7), common::look_from([1.0, 1.0, 1.5], 40.0), 8);
    let e = b.render(&sc).expect_err("must be refused");
    assert!(matches!(e, Error::DeviceLimit(_)), "{e:?}");
    let m = e.to_string();
    assert!(m.contains(&format!("{}x1x2", max + 1)) && m.contains(&max.to_string()), "{m}");
    // The backend stays usable after the refusal.
    let ok = common::scene(common::uniform_u8([4, 4, 4], 7), common::look_from([1.0, 1.0, 1.5], 40.0), 8);
    b.render(&ok).unwrap();
}
