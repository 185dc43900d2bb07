//! Exact Euclidean k-nearest-neighbour search over a row-major f32 matrix.
//!
//! `d(q, g)^2 = |q|^2 + |g|^2 - 2 q.g` with `|g|^2` stored per row, so a
//! single query reads each row once in a multiply-add loop (AVX2 + FMA with
//! two accumulator chains per row where the CPU has them; the loop is then
//! memory-bound on large galleries) split over threads by rayon; a batch of queries is a matrix
//! product (matrixmultiply's sgemm) over blocks of rows.

use rayon::prelude::*;


/// A query or matrix whose shape or values the search refuses.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SearchError {
    #[error("query has {got} values, the gallery holds {expected}-dimensional embeddings")]
    Dimension { expected: usize, got: usize },
    #[error("query batch has {got} values, not a multiple of the dimension {dim}")]
    BatchShape { dim: usize, got: usize },
    #[error("embedding has a NaN or infinite value")]
    NonFinite,
}

/// Rows per parallel task in the single-query scan.
const SCAN_CHUNK_ROWS: usize = 1024;
/// Rows per GEMM block in the batched search.
const GEMM_BLOCK_ROWS: usize = 2048;
/// Below this many rows the scan stays on one thread.
const PARALLEL_MIN_ROWS: usize = 8 * 1024;

/// A neighbour: the row index and the Euclidean distance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Neighbour {
    pub index: usize,
    pub distance: f32,
}

/// Gallery embeddings, one row per entry, with squared norms precomputed.
#[derive(Debug, Clone, Default)]
pub struct EmbeddingMatrix {
    dim: usize,
    data: Vec<f32>,
    norms: Vec<f32>,
}

#[inline(always)]
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        // fixed-size arrays: no bounds checks, so the loop vectorises
        let (x, y): (&[f32; 8], &[f32; 8]) = (x.try_into().unwrap(), y.try_into().unwrap());
        for i in 0..8 {
            acc[i] += x[i] * y[i];
        }
    }
    let mut s = (acc[0] + acc[4]) + (acc[1] + acc[5]) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

/// The k smallest (score, index), sorted ascending; ties keep the lower index.
#[derive(Debug, Clone)]
struct TopK {
    k: usize,
    items: Vec<(f32, usize)>,
}

impl TopK {
    fn new(k: usize) -> Self {
        TopK { k, items: Vec::with_capacity(k + 1) }
    }
    #[inline]
    fn worst(&self) -> f32 {
        if self.k == 0 {
            f32::NEG_INFINITY
        } else if self.items.len() < self.k {
            f32::INFINITY
        } else {
            self.items[self.k - 1].0
        }
    }
    #[inline]
    fn push(&mut self, score: f32, index: usize) {
        if self.k == 0 {
            return;
        }
        if self.items.len() == self.k {
            let (ws, wi) = self.items[self.k - 1];
            if score > ws || (score == ws && index > wi) {
                return;
            }
        }
        let pos = self.items.partition_point(|&(s, i)| s < score || (s == score && i < index));
        self.items.insert(pos, (score, index));
        self.items.truncate(self.k);
    }
    fn merge(mut self, other: TopK) -> TopK {
        for (s, i) in other.items {
            self.push(s, i);
        }
        self
    }
}

/// The scan's inner loop: one pass over the rows, `|g|^2 - 2 q.g` per row.
#[inline(always)]
fn scan_rows(q: &[f32], data: &[f32], norms: &[f32], first: usize, top: &mut TopK) {
    for (j, (g, &n)) in data.chunks_exact(q.len()).zip(norms).enumerate() {
        let s = n - 2.0 * dot(q, g);
        if s < top.worst() {
            top.push(s, first + j);
        }
    }
}

/// The same loop with AVX2 + FMA intrinsics: two accumulator chains per row
/// (half the add-latency chain of `dot`), fused multiply-adds.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn scan_rows_fma(q: &[f32], data: &[f32], norms: &[f32], first: usize, top: &mut TopK) {
    use std::arch::x86_64::*;
    let d = q.len();
    let n8 = d / 8 * 8;
    let qp = q.as_ptr();
    for (j, (g, &n)) in data.chunks_exact(d).zip(norms).enumerate() {
        let gp = g.as_ptr();
        let (mut a0, mut a1) = (_mm256_setzero_ps(), _mm256_setzero_ps());
        let mut c = 0;
        // SAFETY: c + 16 <= n8 <= d = q.len() = g.len(), so every load is in bounds.
        while c + 16 <= n8 {
            a0 = _mm256_fmadd_ps(_mm256_loadu_ps(qp.add(c)), _mm256_loadu_ps(gp.add(c)), a0);
            a1 = _mm256_fmadd_ps(_mm256_loadu_ps(qp.add(c + 8)), _mm256_loadu_ps(gp.add(c + 8)), a1);
            c += 16;
        }
        if c < n8 {
            a0 = _mm256_fmadd_ps(_mm256_loadu_ps(qp.add(c)), _mm256_loadu_ps(gp.add(c)), a0);
        }
        let v = _mm256_add_ps(a0, a1);
        let s4 = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
        let s2 = _mm_add_ps(s4, _mm_movehl_ps(s4, s4));
        let mut p = _mm_cvtss_f32(_mm_add_ss(s2, _mm_shuffle_ps(s2, s2, 1)));
        for (x, y) in q[n8..].iter().zip(&g[n8..]) {
            p += x * y;
        }
        let s = n - 2.0 * p;
        if s < top.worst() {
            top.push(s, first + j);
        }
    }
}

impl EmbeddingMatrix {
    pub fn new(dim: usize) -> Self {
        EmbeddingMatrix { dim, data: Vec::new(), norms: Vec::new() }
    }

    /// From row-major data (`data.len()` a multiple of `dim`).
    pub fn from_rows(dim: usize, data: Vec<f32>) -> Result<Self, SearchError> {
        if dim == 0 || data.len() % dim != 0 {
            return Err(SearchError::BatchShape { dim, got: data.len() });
        }
        if data.iter().any(|v| !v.is_finite()) {
            return Err(SearchError::NonFinite);
        }
        let norms = data.par_chunks(dim).map(|r| dot(r, r)).collect();
        Ok(EmbeddingMatrix { dim, data, norms })
    }

    pub fn dim(&self) -> usize {
        self.dim
    }

    pub fn len(&self) -> usize {
        self.norms.len()
    }

    pub fn is_empty(&self) -> bool {
        self.norms.is_empty()
    }

    pub fn row(&self, i: usize) -> &[f32] {
        &self.data[i * self.dim..(i + 1) * self.dim]
    }

    pub fn as_slice(&self) -> &[f32] {
        &self.data
    }

    pub fn push(&mut self, row: &[f32]) -> Result<(), SearchError> {
        self.check_query(row)?;
        self.norms.push(dot(row, row));
        self.data.extend_from_slice(row);
        Ok(())
    }

    /// Keeps the rows `i` with `keep(i)`, in order (gallery removal).
    pub fn retain_rows(&mut self, keep: impl Fn(usize) -> bool) {
        let d = self.dim;
        let rows: Vec<usize> = (0..self.len()).filter(|&i| keep(i)).collect();
        let mut data = Vec::with_capacity(rows.len() * d);
        for &i in &rows {
            data.extend_from_slice(&self.data[i * d..(i + 1) * d]);
        }
        self.norms = rows.iter().map(|&i| self.norms[i]).collect();
        self.data = data;
    }

    fn check_query(&self, q: &[f32]) -> Result<(), SearchError> {
        if q.len() != self.dim {
            return Err(SearchError::Dimension { expected: self.dim, got: q.len() });
        }
        if q.iter().any(|v| !v.is_finite()) {
            return Err(SearchError::NonFinite);
        }
        Ok(())
    }

    fn finish(q_norm: f32, top: TopK) -> Vec<Neighbour> {
        top.items
            .into_iter()
            .map(|(s, index)| Neighbour { index, distance: (s + q_norm).max(0.0).sqrt() })
            .collect()
    }

    fn scan(&self, q: &[f32], rows: std::ops::Range<usize>, k: usize) -> TopK {
        let mut top = TopK::new(k);
        let d = self.dim;
        let data = &self.data[rows.start * d..rows.end * d];
        let norms = &self.norms[rows.clone()];
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU has AVX2 and FMA, checked just above.
            unsafe { scan_rows_fma(q, data, norms, rows.start, &mut top) };
            return top;
        }
        scan_rows(q, data, norms, rows.start, &mut top);
        top
    }

    /// The `k` nearest rows to `q`, nearest first.
    pub fn search(&self, q: &[f32], k: usize) -> Result<Vec<Neighbour>, SearchError> {
        self.check_query(q)?;
        let n = self.len();
        let k = k.min(n);
        let top = if n < PARALLEL_MIN_ROWS {
            self.scan(q, 0..n, k)
        } else {
            (0..n.div_ceil(SCAN_CHUNK_ROWS))
                .into_par_iter()
                .map(|c| self.scan(q, c * SCAN_CHUNK_ROWS..((c + 1) * SCAN_CHUNK_ROWS).min(n), k))
                .reduce(|| TopK::new(k), TopK::merge)
        };
        Ok(Self::finish(dot(q, q), top))
    }

    /// Inner products of `queries` (b rows) with rows `rows` into `out`
    /// (b x rows.len(), row-major).
    fn gemm_block(&self, queries: &[f32], b: usize, rows: std::ops::Range<usize>, out: &mut [f32]) {
        let d = self.dim;
        let m = rows.len();
        let g = &self.data[rows.start * d..rows.end * d];
        debug_assert_eq!(out.len(), b * m);
        // C (b x m) = Q (b x d) . G^T (d x m); G^T's element (k, j) is g[j*d + k].
        unsafe {
            matrixmultiply::sgemm(
                b, d, m, 1.0,
                queries.as_ptr(), d as isize, 1,
                g.as_ptr(), 1, d as isize,
                0.0,
                out.as_mut_ptr(), m as isize, 1,
            );
        }
    }

    /// The `k` nearest rows for each query of a row-major batch.
    pub fn search_batch(&self, queries: &[f32], k: usize) -> Result<Vec<Vec<Neighbour>>, SearchError> {
        let d = self.dim;
        if queries.len() % d != 0 {
            return Err(SearchError::BatchShape { dim: d, got: queries.len() });
        }
        if queries.iter().any(|v| !v.is_finite()) {
            return Err(SearchError::NonFinite);
        }
        let b = queries.len() / d;
        let n = self.len();
        let k = k.min(n);
        let blocks = n.div_ceil(GEMM_BLOCK_ROWS);
        let tops = (0..blocks)
            .into_par_iter()
            .fold(
                || (vec![TopK::new(k); b], Vec::new()),
                |(mut tops, mut buf): (Vec<TopK>, Vec<f32>), c| {
                    let rows = c * GEMM_BLOCK_ROWS..((c + 1) * GEMM_BLOCK_ROWS).min(n);
                    let m = rows.len();
                    buf.resize(b * m, 0.0);
                    self.gemm_block(queries, b, rows.clone(), &mut buf);
                    let norms = &self.norms[rows.clone()];
                    for (qi, top) in tops.iter_mut().enumerate() {
                        let ip = &buf[qi * m..(qi + 1) * m];
                        for (j, (&p, &nn)) in ip.iter().zip(norms).enumerate() {
                            let s = nn - 2.0 * p;
                            if s < top.worst() {
                                top.push(s, rows.start + j);
                            }
                        }
                    }
                    (tops, buf)
                },
            )
            .map(|(t, _)| t)
            .reduce(
                || vec![TopK::new(k); b],
                |a, c| a.into_iter().zip(c).map(|(x, y)| x.merge(y)).collect(),
            );
        Ok(tops
            .into_iter()
            .enumerate()
            .map(|(qi, top)| {
                let q = &queries[qi * d..(qi + 1) * d];
                Self::finish(dot(q, q), top)
            })
            .collect())
    }

    /// Distances from each query of a batch to every row: b x n, row-major.
    pub fn distances_batch(&self, queries: &[f32]) -> Result<Vec<f32>, SearchError> {
        let d = self.dim;
        if queries.len() % d != 0 {
            return Err(SearchError::BatchShape { dim: d, got: queries.len() });
        }
        let b = queries.len() / d;
        let n = self.len();
        let mut out = vec![0f32; b * n];
        if n == 0 || b == 0 {
            return Ok(out);
        }
        // blocks of queries: one GEMM each against all rows
        const QB: usize = 32;
        out.par_chunks_mut(n * QB).enumerate().for_each(|(bi, block)| {
            let q = &queries[bi * QB * d..(bi * QB * d + block.len() / n * d)];
            let b = block.len() / n;
            self.gemm_block(q, b, 0..n, block);
            for (qi, row) in block.chunks_mut(n).enumerate() {
                let qv = &q[qi * d..(qi + 1) * d];
                let qn = dot(qv, qv);
                for (v, &gn) in row.iter_mut().zip(&self.norms) {
                    *v = (qn + gn - 2.0 * *v).max(0.0).sqrt();
                }
            }
        });
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg(seed: u64, n: usize) -> Vec<f32> {
        let mut s = seed;
        (0..n)
            .map(|_| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((s >> 40) as f32 / (1u64 << 24) as f32) - 0.5
            })
            .collect()
    }

    fn naive(g: &[f32], d: usize, q: &[f32], k: usize) -> Vec<(usize, f32)> {
        let mut all: Vec<(usize, f32)> = g
            .chunks(d)
            .enumerate()
            .map(|(i, r)| (i, r.iter().zip(q).map(|(a, b)| (a - b) * (a - b)).sum::<f32>().sqrt()))
            .collect();
        all.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        all.truncate(k);
        all
    }

    #[test]
    fn retain_rows_searches_like_a_matrix_of_the_kept_rows() {
        let d = 16;
        let g = lcg(7, 40 * d);
        let mut m = EmbeddingMatrix::from_rows(d, g.clone()).unwrap();
        m.retain_rows(|i| i % 3 != 1);
        let kept: Vec<f32> = g.chunks(d).enumerate().filter(|(i, _)| i % 3 != 1).flat_map(|(_, r)| r.to_vec()).collect();
        assert_eq!(m.as_slice(), kept.as_slice());
        let q = lcg(8, d);
        check(&m.search(&q, 5).unwrap(), &naive(&kept, d, &q, 5));
    }

    fn check(got: &[Neighbour], want: &[(usize, f32)]) {
        assert_eq!(got.len(), want.len());
        for (g, w) in got.iter().zip(want) {
            // equal distances may swap order; the distance at each rank must match
            assert!((g.distance - w.1).abs() < 1e-3, "{g:?} vs {w:?}");
        }
        let gi: std::collections::BTreeSet<usize> = got.iter().map(|n| n.index).collect();
        let wi: std::collections::BTreeSet<usize> = want.iter().map(|n| n.0).collect();
        assert_eq!(gi, wi);
    }

    #[test]
    fn single_and_batched_search_agree_with_brute_force() {
        for (n, d, k) in [(1, 3, 5), (100, 7, 5), (5000, 200, 10), (70_000, 16, 3)] {
            let g = lcg(n as u64, n * d);
            let m = EmbeddingMatrix::from_rows(d, g.clone()).unwrap();
            let qs = lcg(99, 5 * d);
            let batch = m.search_batch(&qs, k).unwrap();
            for (qi, q) in qs.chunks(d).enumerate() {
                let want = naive(&g, d, q, k);
                check(&m.search(q, k).unwrap(), &want);
                check(&batch[qi], &want);
            }
            // more queries than one GEMM block holds
            let many = lcg(7, 37 * d);
            let dist = m.distances_batch(&many).unwrap();
            assert_eq!(dist.len(), 37 * n);
            for qi in [0, 31, 32, 36] {
                for (i, w) in naive(&g, d, &many[qi * d..(qi + 1) * d], n) {
                    assert!((dist[qi * n + i] - w).abs() < 1e-3);
                }
            }
        }
    }

    #[test]
    fn portable_scan_matches_brute_force() {
        // the path CPUs without AVX2/FMA take (this machine takes the FMA one)
        for (n, d) in [(50, 7), (300, 200), (64, 203)] {
            let g = lcg(n as u64, n * d);
            let m = EmbeddingMatrix::from_rows(d, g.clone()).unwrap();
            let q = lcg(3, d);
            let mut top = TopK::new(5);
            scan_rows(&q, &m.data, &m.norms, 0, &mut top);
            check(&EmbeddingMatrix::finish(dot(&q, &q), top), &naive(&g, d, &q, 5));
        }
    }

    #[test]
    fn an_exact_copy_is_found_at_distance_zero_first() {
        let d = 200;
        let g = lcg(5, 300 * d);
        let m = EmbeddingMatrix::from_rows(d, g.clone()).unwrap();
        let hit = m.search(&g[123 * d..124 * d], 1).unwrap();
        assert_eq!(hit[0].index, 123);
        assert!(hit[0].distance < 1e-3);
    }

    #[test]
    fn bad_queries_are_typed_errors() {
        let m = EmbeddingMatrix::from_rows(4, vec![0.0; 8]).unwrap();
        assert_eq!(m.search(&[0.0; 3], 1), Err(SearchError::Dimension { expected: 4, got: 3 }));
        assert_eq!(m.search(&[f32::NAN; 4], 1), Err(SearchError::NonFinite));
        assert!(matches!(m.search_batch(&[0.0; 5], 1), Err(SearchError::BatchShape { .. })));
        assert!(matches!(EmbeddingMatrix::from_rows(4, vec![0.0; 5]), Err(SearchError::BatchShape { .. })));
        assert!(m.search(&[0.0; 4], 0).unwrap().is_empty());
        assert_eq!(EmbeddingMatrix::new(4).search(&[0.0; 4], 3).unwrap(), vec![]);
    }
}
