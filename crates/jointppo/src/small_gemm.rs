//! The matrix products of the plain-Rust MLP's forward and backward (`mlp_grad`), at
//! the sizes of continuous control: 64 rows, layers 64 wide or narrower, where a general
//! product's packing of its operands costs as much as the arithmetic.
//!
//! On a CPU with AVX-512 every product runs in one kernel that needs no packing: four rows of
//! `c` at a time, up to 64 columns, held in sixteen registers, and each step over the inner
//! dimension broadcasts four entries of `a` against one row of `b` with fused multiply-adds.
//! That needs the rows of `b` contiguous; where they are not (a weight matrix used transposed),
//! `b` is first copied into a row-major scratch, which costs a fraction of the product. It
//! accumulates in the order of `matrixmultiply`'s own AVX-512 kernel, so on such a CPU the
//! results do not depend on which of the two ran. Elsewhere `matrixmultiply` runs the products,
//! except those with a single row or column, which plain loops do faster.

/// A row-major view with explicit strides, for [`Products::gemm`].
pub struct Mat<'a> {
    data: &'a [f32],
    /// Strides between rows and between columns.
    rs: usize,
    cs: usize,
}

impl<'a> Mat<'a> {
    /// `data` as a row-major matrix `width` wide.
    pub fn rows(data: &'a [f32], width: usize) -> Self {
        Mat {
            data,
            rs: width,
            cs: 1,
        }
    }

    /// The transpose of `data` as a row-major matrix `width` wide.
    pub fn transposed(data: &'a [f32], width: usize) -> Self {
        Mat {
            data,
            rs: 1,
            cs: width,
        }
    }

    /// The index of entry `(rows - 1, cols - 1)`, the last one a `rows x cols` product reads.
    fn last(&self, rows: usize, cols: usize) -> usize {
        (rows - 1) * self.rs + (cols - 1) * self.cs
    }
}

/// Whether the `[m, k] x [k, n]` product has entries at all, after asserting that `a`, `b` and
/// `c` hold every one it reads or writes (the kernels below index without checks).
fn holds_product(m: usize, k: usize, n: usize, a: &Mat, b: &Mat, c: &[f32]) -> bool {
    if m == 0 || n == 0 {
        return false;
    }
    assert!(c.len() >= m * n);
    if k > 0 {
        assert!(a.last(m, k) < a.data.len() && b.last(k, n) < b.data.len());
    }
    true
}

/// The products' scratch: a row-major copy of an operand `b` whose rows are not contiguous,
/// kept between products so that it is allocated once.
#[derive(Default)]
pub struct Products {
    b_rows: Vec<f32>,
}

impl Products {
    /// `c = a b + beta c` for `a` `[m, k]`, `b` `[k, n]` and `c` `[m, n]` contiguous row-major
    /// (`beta` 0 overwrites, as in `sgemm`).
    #[allow(clippy::too_many_arguments)]
    pub fn gemm(&mut self, m: usize, k: usize, n: usize, a: Mat, b: Mat, beta: f32, c: &mut [f32]) {
        if holds_product(m, k, n, &a, &b, c) {
            self.checked_gemm((m, k, n), a, b, beta, c);
        }
    }

    /// [`Products::gemm`] once [`holds_product`] has passed.
    fn checked_gemm(
        &mut self,
        (m, k, n): (usize, usize, usize),
        a: Mat,
        b: Mat,
        beta: f32,
        c: &mut [f32],
    ) {
        #[cfg(target_arch = "x86_64")]
        if k > 0 && avx512::available() {
            return self.in_registers((m, k, n), a, b, avx512::Start::Scaled(beta), c);
        }
        // `matrixmultiply` packs both operands into panels for its 16-wide kernels, which costs
        // more than the product where one side is a single row or column (the critic's value):
        // plain loops over the contiguous dimension are three to four times faster there (a few
        // wide, the Gaussian's means, the panels still pay).
        if m.min(n) == 1 && k > 0 {
            if b.cs == 1 {
                return thin_rows(m, k, n, &a, &b, beta, c);
            }
            if a.cs == 1 && b.rs == 1 {
                return thin_dots(m, k, n, &a, &b, beta, c);
            }
        }
        // SAFETY: `holds_product` keeps every index `sgemm` reads or writes inside the slices.
        unsafe {
            matrixmultiply::sgemm(
                m,
                k,
                n,
                1.0,
                a.data.as_ptr(),
                a.rs as isize,
                a.cs as isize,
                b.data.as_ptr(),
                b.rs as isize,
                b.cs as isize,
                beta,
                c.as_mut_ptr(),
                n as isize,
                1,
            );
        }
    }

    /// `c = a b + bias`, `bias` (`[n]`) added to every row: a layer's forward.
    #[allow(clippy::too_many_arguments)]
    pub fn gemm_bias(
        &mut self,
        m: usize,
        k: usize,
        n: usize,
        a: Mat,
        b: Mat,
        bias: &[f32],
        c: &mut [f32],
    ) {
        assert_eq!(bias.len(), n, "one bias per column");
        if !holds_product(m, k, n, &a, &b, c) {
            return;
        }
        #[cfg(target_arch = "x86_64")]
        if k > 0 && avx512::available() {
            return self.in_registers((m, k, n), a, b, avx512::Start::Bias(bias.as_ptr()), c);
        }
        for row in c[..m * n].chunks_exact_mut(n) {
            row.copy_from_slice(bias);
        }
        self.checked_gemm((m, k, n), a, b, 1.0, c);
    }

    /// The AVX-512 kernel for `[m, k] x [k, n]`, with `b` first copied row-major where its rows
    /// are not contiguous. The caller has checked the CPU and that `a`, `b` and `c` hold the
    /// product's entries.
    #[cfg(target_arch = "x86_64")]
    fn in_registers(
        &mut self,
        (m, k, n): (usize, usize, usize),
        a: Mat,
        b: Mat,
        start: avx512::Start,
        c: &mut [f32],
    ) {
        let b = if b.cs == 1 {
            b
        } else {
            self.b_rows.resize(k * n, 0.0);
            if b.rs == 1 {
                // SAFETY: as below; `b` read as `[n, k]` rows `b.cs` apart, the last at
                // `b.last(k, n)`, and `b_rows` holds `k * n`.
                unsafe { avx512::transpose(b.data, b.cs, n, k, &mut self.b_rows) };
            } else {
                for (p, row) in self.b_rows.chunks_exact_mut(n).enumerate() {
                    row.iter_mut()
                        .enumerate()
                        .for_each(|(j, x)| *x = b.data[p * b.rs + j * b.cs]);
                }
            }
            Mat::rows(&self.b_rows, n)
        };
        // SAFETY: the CPU has AVX-512F and FMA (checked by the caller), as the caller's checks
        // keep every entry the kernel reads inside `a`, `b` and the bias, and every one it
        // writes inside `c`.
        unsafe { avx512::gemm(m, k, n, &a, &b, start, c) }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use super::Mat;
    use std::arch::x86_64::*;

    /// Whether the CPU runs [`gemm`].
    pub fn available() -> bool {
        std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("fma")
    }

    /// [`super::Products::gemm`] for `b` with contiguous rows: blocks of four rows (then single
    /// rows) by up to 64 columns.
    ///
    /// # Safety
    /// The CPU has AVX-512F and FMA; `a` holds `[m, k]`, `b` `[k, n]` and `c` `m * n` entries.
    #[target_feature(enable = "avx512f,fma")]
    pub unsafe fn gemm(
        m: usize,
        k: usize,
        n: usize,
        a: &Mat,
        b: &Mat,
        start: Start,
        c: &mut [f32],
    ) {
        debug_assert_eq!(b.cs, 1);
        let (a_ptr, b_ptr, c_ptr) = (a.data.as_ptr(), b.data.as_ptr(), c.as_mut_ptr());
        for j in (0..n).step_by(64) {
            let width = (n - j).min(64);
            let mut i = 0;
            while i < m {
                let rows = if m - i >= 4 { 4 } else { 1 };
                let block = Block {
                    k,
                    a: a_ptr.add(i * a.rs),
                    a_rs: a.rs,
                    a_cs: a.cs,
                    b: b_ptr.add(j),
                    b_rs: b.rs,
                    width,
                    c: c_ptr.add(i * n + j),
                    c_rs: n,
                    start: match start {
                        Start::Bias(bias) => Start::Bias(bias.add(j)),
                        scaled => scaled,
                    },
                };
                match (rows, width.div_ceil(16)) {
                    (4, 1) => block.run::<4, 1>(),
                    (4, 2) => block.run::<4, 2>(),
                    (4, 3) => block.run::<4, 3>(),
                    (4, _) => block.run::<4, 4>(),
                    (_, 1) => block.run::<1, 1>(),
                    (_, 2) => block.run::<1, 2>(),
                    (_, 3) => block.run::<1, 3>(),
                    (_, _) => block.run::<1, 4>(),
                }
                i += rows;
            }
        }
    }

    /// `dst [cols, rows] = src^T` for `src` `[rows, cols]` with rows `stride` apart, in tiles of
    /// 16 x 16 turned in registers (unpacks, then shuffles of pairs, then of 128-bit quarters
    /// twice): several times faster than entry by entry.
    ///
    /// # Safety
    /// The CPU has AVX-512F; `src` holds `(rows - 1) * stride + cols` entries, `dst` `rows * cols`.
    #[target_feature(enable = "avx512f")]
    pub unsafe fn transpose(src: &[f32], stride: usize, rows: usize, cols: usize, dst: &mut [f32]) {
        debug_assert!(src.len() >= (rows - 1) * stride + cols && dst.len() >= rows * cols);
        for i in (0..rows).step_by(16) {
            for j in (0..cols).step_by(16) {
                let (tile_rows, tile_cols) = ((rows - i).min(16), (cols - j).min(16));
                let from = src.as_ptr().add(i * stride + j);
                let into = dst.as_mut_ptr().add(j * rows + i);
                transpose_tile(from, stride, tile_rows, tile_cols, into, rows);
            }
        }
    }

    /// One tile of [`transpose`]: `rows x cols` (each at most 16) from `src` (rows `src_stride`
    /// apart) into `dst` (rows `dst_stride` apart); lanes outside the tile are neither read
    /// nor written.
    #[inline(always)]
    unsafe fn transpose_tile(
        src: *const f32,
        src_stride: usize,
        rows: usize,
        cols: usize,
        dst: *mut f32,
        dst_stride: usize,
    ) {
        let lanes = |n: usize| ((1u32 << n) - 1) as __mmask16;
        let mut r: [__m512; 16] = std::array::from_fn(|i| {
            if i < rows {
                _mm512_maskz_loadu_ps(lanes(cols), src.add(i * src_stride))
            } else {
                _mm512_setzero_ps()
            }
        });
        let mut t = [_mm512_setzero_ps(); 16];
        for i in (0..16).step_by(2) {
            t[i] = _mm512_unpacklo_ps(r[i], r[i + 1]);
            t[i + 1] = _mm512_unpackhi_ps(r[i], r[i + 1]);
        }
        for b in (0..16).step_by(4) {
            r[b] = _mm512_shuffle_ps::<0x44>(t[b], t[b + 2]);
            r[b + 1] = _mm512_shuffle_ps::<0xEE>(t[b], t[b + 2]);
            r[b + 2] = _mm512_shuffle_ps::<0x44>(t[b + 1], t[b + 3]);
            r[b + 3] = _mm512_shuffle_ps::<0xEE>(t[b + 1], t[b + 3]);
        }
        for b in [0, 8] {
            for q in 0..4 {
                t[b + q] = _mm512_shuffle_f32x4::<0x88>(r[b + q], r[b + 4 + q]);
                t[b + 4 + q] = _mm512_shuffle_f32x4::<0xDD>(r[b + q], r[b + 4 + q]);
            }
        }
        for q in 0..8 {
            r[q] = _mm512_shuffle_f32x4::<0x88>(t[q], t[8 + q]);
            r[8 + q] = _mm512_shuffle_f32x4::<0xDD>(t[q], t[8 + q]);
        }
        for (j, column) in r.iter().enumerate().take(cols) {
            _mm512_mask_storeu_ps(dst.add(j * dst_stride), lanes(rows), *column);
        }
    }

    /// What the product is added to.
    #[derive(Clone, Copy)]
    pub enum Start {
        /// `beta c` (nothing for 0).
        Scaled(f32),
        /// A bias row (`n` entries), the same for every row.
        Bias(*const f32),
    }

    /// One block of `c`: `R` rows by `width` (at most `16 C`) columns.
    struct Block {
        k: usize,
        a: *const f32,
        a_rs: usize,
        a_cs: usize,
        b: *const f32,
        b_rs: usize,
        width: usize,
        c: *mut f32,
        c_rs: usize,
        start: Start,
    }

    impl Block {
        #[inline(always)]
        unsafe fn run<const R: usize, const C: usize>(&self) {
            // Lanes past `width` are masked off: neither read nor written.
            let masks: [__mmask16; C] = std::array::from_fn(|q| {
                let lanes = self.width.saturating_sub(16 * q).min(16);
                ((1u32 << lanes) - 1) as __mmask16
            });
            let mut acc = [[_mm512_setzero_ps(); C]; R];
            for p in 0..self.k {
                let b_row = self.b.add(p * self.b_rs);
                let b: [__m512; C] =
                    std::array::from_fn(|q| _mm512_maskz_loadu_ps(masks[q], b_row.add(16 * q)));
                for (r, acc) in acc.iter_mut().enumerate() {
                    let s = _mm512_set1_ps(*self.a.add(r * self.a_rs + p * self.a_cs));
                    for (acc, &b) in acc.iter_mut().zip(&b) {
                        *acc = _mm512_fmadd_ps(s, b, *acc);
                    }
                }
            }
            for (r, acc) in acc.iter().enumerate() {
                let c_row = self.c.add(r * self.c_rs);
                for (q, &sum) in acc.iter().enumerate() {
                    let out = c_row.add(16 * q);
                    let sum = match self.start {
                        Start::Scaled(0.0) => sum,
                        Start::Scaled(beta) => _mm512_fmadd_ps(
                            _mm512_set1_ps(beta),
                            _mm512_maskz_loadu_ps(masks[q], out),
                            sum,
                        ),
                        Start::Bias(bias) => {
                            _mm512_add_ps(_mm512_maskz_loadu_ps(masks[q], bias.add(16 * q)), sum)
                        }
                    };
                    _mm512_mask_storeu_ps(out, masks[q], sum);
                }
            }
        }
    }
}

jointppo_policy::widest! {
    /// The product for `b` with contiguous rows: `c = beta c + sum_p a[:, p] b[p]`, a row of
    /// `b` at a time.
    fn thin_rows(m: usize, k: usize, n: usize, a: &Mat, b: &Mat, beta: f32, c: &mut [f32]) {
        let c = &mut c[..m * n];
        if beta == 0.0 {
            c.fill(0.0);
        } else {
            c.iter_mut().for_each(|x| *x *= beta);
        }
        for p in 0..k {
            let b_row = &b.data[p * b.rs..p * b.rs + n];
            for (i, row) in c.chunks_exact_mut(n).enumerate() {
                let s = a.data[i * a.rs + p * a.cs];
                row.iter_mut().zip(b_row).for_each(|(x, &y)| *x += s * y);
            }
        }
    }
}

jointppo_policy::widest! {
    /// The product for `a` with contiguous rows and `b` with contiguous columns: every entry of
    /// `c` is a dot product, four rows of `a` at a time against each column of `b`.
    fn thin_dots(m: usize, k: usize, n: usize, a: &Mat, b: &Mat, beta: f32, c: &mut [f32]) {
        let row = |i: usize| &a.data[i * a.rs..i * a.rs + k];
        let mut put = |i: usize, j: usize, d: f32| {
            let x = &mut c[i * n + j];
            *x = if beta == 0.0 { d } else { beta * *x + d };
        };
        let blocks = m / 4 * 4;
        for i in (0..blocks).step_by(4) {
            for j in 0..n {
                let col = &b.data[j * b.cs..j * b.cs + k];
                let d = dot4([row(i), row(i + 1), row(i + 2), row(i + 3)], col);
                for (r, d) in d.into_iter().enumerate() {
                    put(i + r, j, d);
                }
            }
        }
        for i in blocks..m {
            for j in 0..n {
                put(i, j, dot4([row(i); 4], &b.data[j * b.cs..j * b.cs + k])[0]);
            }
        }
    }
}

/// Four dot products against one vector `v`, each in sixteen lanes: four independent chains of
/// additions that vectorise and overlap (one dot product at a time waits on its own additions).
#[inline(always)]
fn dot4(rows: [&[f32]; 4], v: &[f32]) -> [f32; 4] {
    let n = v.len();
    // Cut to one length first, so that the loop below needs no bounds checks.
    let [r0, r1, r2, r3] = rows.map(|r| &r[..n]);
    let mut lanes = [[0f32; 16]; 4];
    let chunks = v
        .chunks_exact(16)
        .zip(r0.chunks_exact(16))
        .zip(r1.chunks_exact(16))
        .zip(r2.chunks_exact(16))
        .zip(r3.chunks_exact(16));
    for ((((v, a), b), c), d) in chunks {
        for q in 0..16 {
            lanes[0][q] += a[q] * v[q];
            lanes[1][q] += b[q] * v[q];
            lanes[2][q] += c[q] * v[q];
            lanes[3][q] += d[q] * v[q];
        }
    }
    let whole = n / 16 * 16;
    let mut out = [0f32; 4];
    for ((o, l), r) in out.iter_mut().zip(&lanes).zip([r0, r1, r2, r3]) {
        let tail: f32 = r[whole..].iter().zip(&v[whole..]).map(|(x, y)| x * y).sum();
        *o = l.iter().sum::<f32>() + tail;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::{Mat, Products};

    /// Entries in [-1, 1) from a fixed sequence.
    fn entries(n: usize, seed: usize) -> Vec<f32> {
        (0..n)
            .map(|i| ((i * 7919 + seed * 104_729) % 2003) as f32 / 1001.5 - 1.0)
            .collect()
    }

    /// The transpose of row-major `[rows, cols]` `x`.
    fn transpose(x: &[f32], rows: usize, cols: usize) -> Vec<f32> {
        let mut t = vec![0.0; x.len()];
        for i in 0..rows {
            for j in 0..cols {
                t[j * rows + i] = x[i * cols + j];
            }
        }
        t
    }

    /// Every path (the AVX-512 kernel with its 4-row and single-row blocks, masked tails and
    /// transposing copy, or the thin loops and `matrixmultiply`) against the textbook product,
    /// for each layout of `a` and `b` (rows or transposed), overwriting, accumulating and
    /// adding a bias row.
    #[test]
    fn products_match_the_textbook_product() {
        let mut products = Products::default();
        for (m, k, n) in [
            (64, 64, 64),
            (64, 17, 64),
            (64, 64, 6),
            (6, 64, 64),
            (64, 6, 64),
            (64, 64, 17),
            (64, 64, 1),
            (1, 64, 64),
            (5, 3, 70),
            (130, 33, 129),
            (3, 1, 2),
        ] {
            let (a, b, c0) = (entries(m * k, 1), entries(k * n, 2), entries(m * n, 3));
            let (a_t, b_t) = (transpose(&a, m, k), transpose(&b, k, n));
            let bias = &c0[..n];
            let product = |e: usize| -> f64 {
                let (i, j) = (e / n, e % n);
                (0..k)
                    .map(|p| a[i * k + p] as f64 * b[p * n + j] as f64)
                    .sum()
            };
            let view = |v: usize| match v {
                0 => (Mat::rows(&a, k), Mat::rows(&b, n)),
                1 => (Mat::rows(&a, k), Mat::transposed(&b_t, k)),
                2 => (Mat::transposed(&a_t, m), Mat::rows(&b, n)),
                _ => (Mat::transposed(&a_t, m), Mat::transposed(&b_t, k)),
            };
            for v in 0..4 {
                for run in ["beta 0", "beta 1", "bias"] {
                    let start = |e: usize| match run {
                        "beta 0" => 0.0,
                        "beta 1" => c0[e] as f64,
                        _ => bias[e % n] as f64,
                    };
                    let (a_view, b_view) = view(v);
                    let mut c = c0.clone();
                    match run {
                        "beta 0" => products.gemm(m, k, n, a_view, b_view, 0.0, &mut c),
                        "beta 1" => products.gemm(m, k, n, a_view, b_view, 1.0, &mut c),
                        _ => products.gemm_bias(m, k, n, a_view, b_view, bias, &mut c),
                    }
                    for (e, &got) in c.iter().enumerate() {
                        let want = product(e) + start(e);
                        assert!(
                            (got as f64 - want).abs() < 1e-4 * (1.0 + want.abs()),
                            "{m}x{k}x{n} view {v} {run} entry {e}: {got} against {want}"
                        );
                    }
                }
            }
        }
    }
}
