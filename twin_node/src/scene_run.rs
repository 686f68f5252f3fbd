use anyhow::Result;
#[derive(clap::Args, Debug)]
pub struct SimArgs {}
pub fn run(_a: SimArgs) -> Result<()> {
    Ok(())
}
