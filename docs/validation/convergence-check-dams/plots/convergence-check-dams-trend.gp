set terminal png size 900,500 font ',10' noenhanced
set grid
set key outside right top vertical box samplen 2
set output 'convergence-check-dams-trend.png'
set xlabel 'resolution.dx (m)'
set ylabel 'run-out (m)'
set title 'convergence-check-dams: runout_m against resolution.dx'
plot 'convergence-check-dams-trend.dat' index 0 using 1:2:8:9 with yerrorlines title 'cases'
set output 'convergence-check-dams-force.png'
set ylabel 'peak force on one baffle or dam (N)'
set title 'convergence-check-dams: peak force on one structure and the Eq. 34 band'
plot 'convergence-check-dams-trend.dat' index 0 using 1:4:5 with filledcurves fs transparent solid 0.2 title 'Eq. 34 (cases)', 'convergence-check-dams-trend.dat' index 0 using 1:3:10:11 with yerrorlines title 'peak force (cases)'
set output 'convergence-check-dams-volume.png'
set ylabel 'volume past the plane at the end (m3)'
set title 'convergence-check-dams: volume past each flow plane'
plot 'convergence-check-dams-trend.dat' index 0 using 1:6:12:13 with yerrorlines title 'past p1 (cases)', 'convergence-check-dams-trend.dat' index 0 using 1:7:14:15 with yerrorlines title 'past p2 (cases)'
