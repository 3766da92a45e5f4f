//! The learning curve of `obqac train rl`: one record per episode, its CSV line and header. The
//! trainer (`obqac-train`) writes them and [`crate::plots::plot_learning_curve`] draws them, so
//! the format is defined once, here, where both reach it.

/// The header line of the learning-curve CSV.
pub const CSV_HEADER: &str = "episode,return,success,critic_loss,actor_loss,eval_success,eval_return";

/// One line of the learning curve.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeRecord {
    /// 1-based episode.
    pub episode: u64,
    /// Sum of rewards (with exploration noise).
    pub ret: f64,
    /// Ended within 0.05 m of the target.
    pub success: bool,
    /// Mean critic loss of the episode's updates (NaN: none yet).
    pub critic_loss: f64,
    /// Mean actor loss.
    pub actor_loss: f64,
    /// Greedy evaluation after this episode: (success rate, mean return).
    pub eval: Option<(f64, f64)>,
}

/// One CSV line; empty evaluation cells between evaluations, empty losses before learning.
pub fn csv_line(r: &EpisodeRecord) -> String {
    let num = |v: f64| if v.is_finite() { format!("{v}") } else { String::new() };
    let (es, er) = r.eval.map_or((String::new(), String::new()), |(s, ret)| (num(s), num(ret)));
    format!(
        "{},{},{},{},{},{es},{er}",
        r.episode,
        num(r.ret),
        u8::from(r.success),
        num(r.critic_loss),
        num(r.actor_loss)
    )
}
