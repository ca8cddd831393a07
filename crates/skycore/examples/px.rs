use skycore::io::skyb::BasisFile;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let f = BasisFile::read(a[1].as_ref()).unwrap();
    let (x, y): (usize, usize) = (a[2].parse().unwrap(), a[3].parse().unwrap());
    for dy in -1i64..=1 {
        for dx in -1i64..=1 {
            let i = (y as i64 + dy) as usize * f.gbuffer.width + (x as i64 + dx) as usize;
            let s = f.gbuffer.index[i];
            if s == u32::MAX {
                println!("sky");
                continue;
            }
            let s = f.gbuffer.surfaces[s as usize];
            println!(
                "{},{},{},{},{},{}  mat {}",
                s.pos.x, s.pos.y, s.pos.z, s.normal.x, s.normal.y, s.normal.z, s.material
            );
        }
    }
}
