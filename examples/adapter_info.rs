//! Prints the wgpu adapter, its backend and whether it offers SHADER_F64.
fn main() {
    let instance =
        wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
    match pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions::default())) {
        Ok(a) => {
            let i = a.get_info();
            println!(
                "{} | {} {} | {:?} | SHADER_F64: {}",
                i.name,
                i.driver,
                i.driver_info,
                i.backend,
                a.features().contains(wgpu::Features::SHADER_F64)
            );
        }
        Err(e) => println!("no adapter: {e}"),
    }
}
