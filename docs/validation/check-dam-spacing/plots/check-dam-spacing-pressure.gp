set terminal png size 900,500 font ',10' noenhanced
set grid
set key outside right top vertical box samplen 2
set output 'check-dam-spacing-pressure.png'
set xlabel 'pressure (kPa)'
set ylabel 'height above the bed (m)'
set title 'check-dam-spacing: pressure on row 1 at peak force'
plot 'check-dam-spacing-pressure.dat' index 0 using 1:2 with linespoints title 'rules.check_dam_spacing.n=0.5 (t = 0.49 s)', 'check-dam-spacing-pressure.dat' index 1 using 1:2 with linespoints title 'rules.check_dam_spacing.n=0.6667 (t = 0.49 s)', 'check-dam-spacing-pressure.dat' index 2 using 1:2 with linespoints title 'rules.check_dam_spacing.n=0.75 (t = 0.49 s)'
