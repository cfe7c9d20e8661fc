//! GPU timestamps with named spans instead of slot arithmetic (after wgpu's
//! `timestamp_queries` example): `let s = ts.begin(cmd, "lighting"); ...; ts.end(cmd, s)`, and
//! after the work completes `ts.read(ctx)` returns each span's name and milliseconds.

use ash::vk;

use super::Context;
use crate::error::{Result, VkContext};

/// A named interval between two timestamp queries.
#[derive(Clone, Copy, Debug)]
pub struct Span {
    begin: u32,
}

/// One measured span.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SpanTime {
    pub name: &'static str,
    pub ms: f64,
}

/// A timestamp query pool and the spans recorded into it this frame.
pub struct Timestamps {
    pool: vk::QueryPool,
    capacity: u32,
    spans: Vec<(&'static str, u32)>,
    next: u32,
    period_ns: f64,
}

impl Timestamps {
    /// `None` where the queue cannot write timestamps.
    pub fn new(ctx: &Context, capacity: u32) -> Result<Option<Timestamps>> {
        if !ctx.timestamps {
            return Ok(None);
        }
        let info = vk::QueryPoolCreateInfo::default()
            .query_type(vk::QueryType::TIMESTAMP)
            .query_count(capacity.max(2));
        // SAFETY: a valid create info on this context's device.
        let pool = unsafe { ctx.device.create_query_pool(&info, None) }.vk("vkCreateQueryPool")?;
        ctx.name(pool, "pass timestamps");
        Ok(Some(Timestamps {
            pool,
            capacity: capacity.max(2),
            spans: Vec::new(),
            next: 0,
            period_ns: ctx.properties.limits.timestamp_period as f64,
        }))
    }

    /// Spans this pool can hold per frame.
    pub fn span_capacity(&self) -> u32 {
        self.capacity / 2
    }

    /// Start a frame: reset every query (recorded into `cmd`) and forget last frame's spans.
    pub fn reset(&mut self, ctx: &Context, cmd: vk::CommandBuffer) {
        // SAFETY: `cmd` is recording, outside a render pass; the pool belongs to this device.
        unsafe {
            ctx.device
                .cmd_reset_query_pool(cmd, self.pool, 0, self.capacity)
        };
        self.spans.clear();
        self.next = 0;
    }

    /// Begin a span; `None` once the pool is full (the span is then simply not timed).
    pub fn begin(
        &mut self,
        ctx: &Context,
        cmd: vk::CommandBuffer,
        name: &'static str,
    ) -> Option<Span> {
        if self.next + 2 > self.capacity {
            return None;
        }
        let begin = self.next;
        self.next += 2;
        self.spans.push((name, begin));
        // SAFETY: `cmd` is recording and query `begin` was reset this frame.
        unsafe {
            ctx.device.cmd_write_timestamp2(
                cmd,
                vk::PipelineStageFlags2::TOP_OF_PIPE,
                self.pool,
                begin,
            )
        };
        Some(Span { begin })
    }

    /// End a span once every command recorded since `begin` has finished.
    pub fn end(&mut self, ctx: &Context, cmd: vk::CommandBuffer, span: Option<Span>) {
        if let Some(s) = span {
            // SAFETY: as in `begin`; `s.begin + 1` is the span's reserved second query.
            unsafe {
                ctx.device.cmd_write_timestamp2(
                    cmd,
                    vk::PipelineStageFlags2::ALL_COMMANDS,
                    self.pool,
                    s.begin + 1,
                )
            };
        }
    }

    /// The spans of the last frame, in recording order, and the whole frame (first begin to
    /// last end). With `wait`, blocks until the results exist; without, `Ok(None)` if the
    /// work has not finished yet.
    pub fn read(&self, ctx: &Context, wait: bool) -> Result<Option<(Vec<SpanTime>, f64)>> {
        if self.next == 0 {
            return Ok(Some((Vec::new(), 0.0)));
        }
        let mut ticks = vec![0u64; self.next as usize];
        let mut flags = vk::QueryResultFlags::TYPE_64;
        if wait {
            flags |= vk::QueryResultFlags::WAIT;
        }
        // SAFETY: queries 0..next were written by a submitted command buffer (the caller's
        // contract); `ticks` has room for each as u64.
        let got = unsafe {
            ctx.device
                .get_query_pool_results(self.pool, 0, &mut ticks, flags)
        };
        match got {
            Ok(()) => {}
            Err(vk::Result::NOT_READY) if !wait => return Ok(None),
            Err(e) => return Err(e).vk("vkGetQueryPoolResults"),
        }
        let ms = |a: u64, b: u64| b.saturating_sub(a) as f64 * self.period_ns * 1e-6;
        let spans = self
            .spans
            .iter()
            .map(|&(name, b)| SpanTime {
                name,
                ms: ms(ticks[b as usize], ticks[b as usize + 1]),
            })
            .collect();
        let first = ticks.iter().step_by(2).copied().min().unwrap_or(0);
        let last = ticks.iter().skip(1).step_by(2).copied().max().unwrap_or(0);
        Ok(Some((spans, ms(first, last))))
    }

    pub fn destroy(&mut self, ctx: &Context) {
        if self.pool != vk::QueryPool::null() {
            // SAFETY: the owner waited for the GPU; the pool is destroyed once.
            unsafe { ctx.device.destroy_query_pool(self.pool, None) };
            self.pool = vk::QueryPool::null();
        }
    }
}
