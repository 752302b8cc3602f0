set terminal png size 900,500 font ',10' noenhanced
set grid
set key outside right top vertical box samplen 2
set output 'numerics-strip-pressure.png'
set xlabel 'pressure (kPa)'
set ylabel 'height above the bed (m)'
set title 'numerics-strip: pressure on row 1 at peak force'
plot 'numerics-strip-pressure.dat' index 0 using 1:2 with linespoints title 'numerics.cfl=0.2 numerics.sound_speed=35 (t = 0.44 s)', 'numerics-strip-pressure.dat' index 1 using 1:2 with linespoints title 'numerics.cfl=0.4 numerics.sound_speed=35 (t = 0.44 s)', 'numerics-strip-pressure.dat' index 2 using 1:2 with linespoints title 'numerics.cfl=0.3 numerics.sound_speed=35 (t = 0.4401 s)', 'numerics-strip-pressure.dat' index 3 using 1:2 with linespoints title 'numerics.cfl=0.2 numerics.sound_speed=25 (t = 0.46 s)', 'numerics-strip-pressure.dat' index 4 using 1:2 with linespoints title 'numerics.cfl=0.2 numerics.sound_speed=50 (t = 0.43 s)'
